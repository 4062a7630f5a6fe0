"""OMSimulator (CLI and Python package) runs our .ssp archives without host-env, and our
master's ``omsimulator`` scheme reproduces it (Jacobi stepping, propagation in dependency
order, feed-through outputs re-read after their inputs are set).

Tolerances, bump system, 6 s at 1 ms: 1e-9 on zs, zdef (m) and alpha_hat; 1e-9 relative to
its peak on controller.F_req. The bump's controller holds its request (no feed-through), so
there our Jacobi is the same scheme.

OMSimulator: ``$SFTC_OMSIMULATOR``, else shared/tools/omsimulator (skipped if absent).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from master.interop import hosts as interop
from master.interop import ssp

SIGNALS = ["plant.zs", "plant.zdef", "estimator.alpha_hat", "controller.F_req"]
HOME, WHERE = interop.shared_tool("SFTC_OMSIMULATOR", "omsimulator")
pytestmark = [pytest.mark.interop, pytest.mark.needs_tools,
              pytest.mark.skipif(HOME is None, reason=f"OMSimulator not found: {WHERE}")]


@pytest.fixture(scope="module")
def bump(fmu_dir: Path, tmp_path_factory) -> Path:
    return ssp.export("bump", "ftc", tmp_path_factory.mktemp("oms") / "bump_ftc.ssp", fmu_dir)


@pytest.fixture(scope="module")
def ours(bump):
    return {alg: interop.run_ours(bump, SIGNALS, algorithm=alg)
            for alg in ("omsimulator", "jacobi")}


def _tol(ref) -> dict[str, float]:
    tol = dict.fromkeys(SIGNALS, 1e-9)
    tol["controller.F_req"] = 1e-9 * float(np.max(np.abs(ref["controller.F_req"])))
    return tol


@pytest.mark.parametrize("tool", ["omsimulator-cli", "omsimulator-python"])
def test_omsimulator_runs_the_bump_and_matches_our_omsimulator_scheme(bump, ours, tool):
    res = interop.run(tool, bump, SIGNALS)
    ref = ours["omsimulator"]
    diffs = interop.max_differences(ref, res, SIGNALS)
    tol = _tol(ref)
    assert all(diffs[s] <= tol[s] for s in SIGNALS), (diffs, tol)
    # no output of the bump's FMUs that another reads has feed-through (the controller
    # holds its request), so re-reading after the inputs are set changes nothing: the
    # scheme coincides with Jacobi here (the passive system below shows the difference)
    jacobi = interop.max_differences(ref, ours["jacobi"], SIGNALS)
    assert all(v <= 1e-12 for v in jacobi.values()), jacobi


def test_a_discarded_step_is_reported_although_omsimulator_says_ok(fmu_dir, tmp_path):
    """The plant discards the step (F_req leaves its range at the bump); OMSimulator stops
    there yet exits 0: the runner sees the short result and names the FMU's message."""
    system = ssp.scenario_system("passive_c0", "ftc", fmu_dir)
    system.instance("controller").start_values["c"] = 1e9
    bad = ssp.write(system, tmp_path / "bad.ssp", 1e-3, 2.0)
    with pytest.raises(interop.InteropError, match="although it reported success") as e:
        interop.run_omsimulator_cli(bad, ["plant.zs"])
    assert "F_req" in str(e.value)


def test_dependency_order_of_the_passive_damper(fmu_dir):
    """Destinations whose sources have feed-through outputs come after those sources (the
    passive damper's F_req = c zdef_dot; the bump's LPV controller has none)."""
    from master.engine.exchange import Network
    from master.engine.slave import Slave

    system = ssp.scenario_system("passive_c0", "ftc", fmu_dir)
    slaves = {i.name: Slave(i.name, i.fmu, lambda *a: None) for i in system.instances}
    try:
        net = Network(system, slaves)
        order = [i.dst.name for i in net.dependency_order()]
    finally:
        for s in slaves.values():
            s.free()
    assert order.index("controller") < order.index("plant")
