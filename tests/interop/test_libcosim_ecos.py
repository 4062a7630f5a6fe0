"""The exported .ssp gives the same answer in libcosim, Ecos (in-process and the C++ CLI)
as in our master, run in the same coupling scheme (Jacobi: all three step every FMU with
the inputs of the previous communication point, then transfer once).

Every third-party run is in a subprocess (master.interop.hosts.run_isolated), so a crash of a
native host is a test failure, not a dead pytest.

Tolerances (max |difference| over the whole run, 6 s at 1 ms):
* libcosim and ecospy, passive system with a feed-through damper: 1e-12 (seen: 1e-16
  libcosim, 1e-14 ecospy, whose time is accumulated by addition).
* ecospy, bump system: 1e-9 m in zs, zdef and 1e-9 in alpha_hat (seen: 1e-14, 2e-13).
* ecos CLI: 2e-6 (it writes its CSV with 6 decimals; seen: 5e-7, the rounding).
* libcosim, bump system: 1e-9 (seen: 7e-16 m, 6e-13 in alpha_hat). libcosim hands
  fmi2DoStep h = t(k+1) - t(k) computed in double from integer nanoseconds, so h jitters
  by an ulp; the estimator's road-flag hold timer treats a rounding-size remainder as zero
  so it releases on the same step (before that fix alpha_hat differed by 7.4e-3). Our
  master with libcosim's time arithmetic reproduces libcosim bit for bit (tested below).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

from master.interop import hosts as interop
from master.interop import ssp

pytestmark = pytest.mark.interop

PLANT = ["plant.zs", "plant.zdef"]
BUMP = PLANT + ["estimator.alpha_hat"]


def _require(module: str) -> None:
    """The interop group is part of the test set-up (README, .ci/run): missing is a failure."""
    if importlib.util.find_spec(module) is None:
        pytest.fail(f"{module} is not installed: pip install -e '.[test,interop]'")


@pytest.fixture(scope="module")
def ssps(fmu_dir: Path, tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("interop")
    return {"passive_c0": ssp.export("passive_c0", "ftc", out / "passive_c0.ssp", fmu_dir),
            "bump": ssp.export("bump", "ftc", out / "bump_ftc.ssp", fmu_dir)}


@pytest.fixture(scope="module")
def ours(ssps) -> dict[str, object]:
    """Our master, Jacobi, in a subprocess like the others (same FMU process state)."""
    return {k: interop.run_isolated("ours", p, BUMP if k == "bump" else PLANT)
            for k, p in ssps.items()}


def _bump(ssps):
    return ssps["bump"]


def _check(ref, res, signals, tol: dict[str, float]) -> dict[str, float]:
    diffs = interop.max_differences(ref, res, signals)
    bad = {s: d for s, d in diffs.items() if not d <= tol[s]}
    assert not bad, f"{res.metadata.get('tool')}: max differences {diffs} exceed {tol}"
    return diffs


def test_host_env_points_at_this_installation():
    env = interop.host_env()
    assert set(env) == {"LD_PRELOAD", "PYTHONHOME", "PYTHONPATH"}
    assert Path(env["LD_PRELOAD"]).is_file() and "libpython" in env["LD_PRELOAD"]
    assert Path(env["PYTHONHOME"]).is_dir()
    numpy_dir = Path(importlib.util.find_spec("numpy").origin).parent.parent
    assert str(numpy_dir) in env["PYTHONPATH"].split(os.pathsep)


@pytest.mark.parametrize("tool, tol", [("libcosim", 1e-12), ("ecospy", 1e-12),
                                       ("ecos-cli", 2e-6)])
def test_feedthrough_passive_system_matches(ssps, ours, tool, tol):
    _require("libcosimpy" if tool == "libcosim" else "ecospy")
    res = interop.run_isolated(tool, ssps["passive_c0"], PLANT)
    _check(ours["passive_c0"], res, PLANT, dict.fromkeys(PLANT, tol))


def test_bump_system_matches_in_ecospy(ssps, ours):
    _require("ecospy")
    res = interop.run_isolated("ecospy", _bump(ssps), BUMP)
    _check(ours["bump"], res, BUMP, dict.fromkeys(BUMP, 1e-9))


def test_bump_system_matches_in_libcosim(ssps, ours):
    _require("libcosimpy")
    res = interop.run_isolated("libcosim", _bump(ssps), BUMP)
    _check(ours["bump"], res, BUMP, dict.fromkeys(BUMP, 1e-9))


def test_libcosim_is_our_jacobi_with_its_time_arithmetic(ssps):
    """With t and h formed as libcosim forms them (integer ns, h = t(k+1) - t(k) in
    double), our Jacobi master and libcosim agree to the bit."""
    _require("libcosimpy")
    from master.engine.fmi import stepping

    path = _bump(ssps)
    ref = interop.run_isolated("libcosim", path, BUMP)

    def ns_do_step(slave, t, h):
        n0 = round(t * 1e9)
        t0 = n0 / 1e9
        slave.fmu.doStep(t0, (n0 + round(h * 1e9)) / 1e9 - t0)

    res = interop.run_ours(path, BUMP, calls=stepping(ns_do_step))
    _check(ref, res, BUMP, dict.fromkeys(BUMP, 0.0))


def test_bump_system_matches_in_the_ecos_cli_in_a_clean_environment(ssps, ours):
    """env -i PATH=/usr/bin:/bin HOME=...: the FMUs' loader brings the recorded Python."""
    _require("ecospy")
    res = interop.run_isolated("ecos-cli", _bump(ssps), BUMP)
    _check(ours["bump"], res, BUMP, dict.fromkeys(BUMP, 2e-6))


def test_ecos_cli_with_host_env_still_works(ssps, ours):
    """A host that chooses its own Python (host-env: LD_PRELOAD, PYTHONHOME, PYTHONPATH)."""
    _require("ecospy")
    res = interop.run_ecos_cli(ssps["passive_c0"], PLANT, env=interop.host_env(), timeout=300)
    _check(ours["passive_c0"], res, PLANT, dict.fromkeys(PLANT, 2e-6))
