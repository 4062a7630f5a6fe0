"""Portable FMUs (``semiactive-ftc build --portable``) on a machine without Python.

The C hosts (fmuCheck, fmusim, OMSimulator, and tests/c_host/two_fmus.c for two FMUs in
one process) run in a mount namespace that hides the checkout, the venv, the building
Python and Debian's Python 3.11 (tests/hidden_python.py), with a fresh HOME, so the
runtime cache starts empty. Outputs are compared with the normal FMUs' in the same host
outside the namespace: bit-identical (fmuCheck writes 17 significant digits, fmusim
``%.16g``, OMSimulator 12).

Another Python host: ``$SFTC_OTHER_NUMPY_PYTHON`` (a python of a venv made from
/usr/bin/python3.11 with fmpy and a numpy other than the building one), else
``.venv-other-numpy/bin/python``, which scripts/test.sh creates.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmus import portable as portable_fmu
from fmus import runtime_bundle
from master.interop import hosts as interop
from master.interop import ssp
from master.interop.hosts import ROOT, clean_env
from tests import checkers as ck
from tests import hidden_python
from tests.c_hosts import compile_host, extract

pytestmark = [pytest.mark.interop,
              pytest.mark.skipif(bool(hidden_python.REASON), reason=hidden_python.REASON)]
OTHER_PYTHON = Path(os.environ.get("SFTC_OTHER_NUMPY_PYTHON")
                    or ROOT / ".venv-other-numpy" / "bin" / "python")
SIGNALS = ["plant.zs", "plant.zdef", "estimator.alpha_hat", "controller.F_req"]
MB = 1e6
REFUSAL = "this process already runs the Python runtime bundled with another portable FMU"


@pytest.fixture(scope="module")
def portable(portable_fmu_dir, tmp_path_factory) -> Path:
    """The portable FMUs, copied out of the checkout (which the namespace hides)."""
    folder = tmp_path_factory.mktemp("portable_fmus")
    for model in ck.MODELS:
        shutil.copy2(portable_fmu_dir / f"{model}.fmu", folder)
    return folder


@pytest.fixture(scope="module")
def inputs(fmu_dir, tmp_path_factory):
    return ck.input_files(fmu_dir, tmp_path_factory.mktemp("portable_inputs"))


def _outside(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, env=clean_env(), capture_output=True, text=True,
                          timeout=600, stdin=subprocess.DEVNULL)


def _dirs(tmp: Path, *names: str) -> list[Path]:
    out = [tmp / n for n in names]
    for d in out:
        d.mkdir()
    return out


@pytest.mark.needs_tools
@pytest.mark.skipif(ck.FMUCHECK is None, reason=f"fmuCheck.linux64 not found: {ck.FMUCHECK_WHERE}")
@pytest.mark.parametrize("model", ck.MODELS)
def test_fmucheck_without_python(fmu_dir, portable, inputs, tmp_path, model):
    in_csv, exp = inputs[model]
    mine, ref, work = _dirs(tmp_path, "portable", "normal", "work")
    r = hidden_python.run(ck.fmucheck_command(portable / f"{model}.fmu", exp, in_csv,
                                              mine / "out.csv", mine), work, tmp_path / "home")
    text = r.stdout + r.stderr
    assert r.returncode == 0, text[-3000:]
    assert ck.is_clean(ck.fmucheck_summary(text)), ck.fmucheck_summary(text)
    n = _outside(ck.fmucheck_command(fmu_dir / f"{model}.fmu", exp, in_csv, ref / "out.csv", ref),
                 work)
    assert n.returncode == 0, (n.stdout + n.stderr)[-3000:]
    assert (mine / "out.csv").read_text() == (ref / "out.csv").read_text()


@pytest.mark.needs_tools
@pytest.mark.skipif(ck.FMUSIM is None, reason=f"fmusim not found: {ck.FMUSIM_WHERE}")
@pytest.mark.parametrize("model", ck.MODELS)
def test_fmusim_without_python(fmu_dir, portable, inputs, tmp_path, model):
    in_csv, exp = inputs[model]
    mine, ref, work = _dirs(tmp_path, "portable", "normal", "work")
    args = [(mine / "out.csv", mine / "calls.log", mine / "fmu.log"),
            (ref / "out.csv", ref / "calls.log", ref / "fmu.log")]
    r = hidden_python.run(ck.fmusim_command(portable / f"{model}.fmu", exp, in_csv, *args[0]),
                          work, tmp_path / "home")
    text = r.stdout + r.stderr
    assert r.returncode == 0, text[-3000:]
    assert not re.search(r"(?i)warning|error", text), text[-3000:]
    assert not re.search(r"(?i)warning|error|fatal", (mine / "fmu.log").read_text())
    calls = (mine / "calls.log").read_text().splitlines()
    assert calls[0].startswith("fmi2Instantiate(") and all(c.endswith("-> OK") for c in calls)
    n = _outside(ck.fmusim_command(fmu_dir / f"{model}.fmu", exp, in_csv, *args[1]), work)
    assert n.returncode == 0, (n.stdout + n.stderr)[-3000:]
    assert (mine / "out.csv").read_text() == (ref / "out.csv").read_text()


@pytest.mark.needs_tools
@pytest.mark.skipif(ck.FMUSIM is None, reason=f"fmusim not found: {ck.FMUSIM_WHERE}")
def test_normal_fmu_without_python_says_what_to_do(fmu_dir, tmp_path):
    """The control: in the namespace the normal FMU finds no Python, and its one message
    tells a user of another machine which Python and variables to set, and --portable."""
    fmu = shutil.copy2(fmu_dir / "PassiveDamper.fmu", tmp_path)
    r = hidden_python.run([ck.FMUSIM, "--interface-type", "cs", "--stop-time", "0.01",
                           "--log-level", "error", fmu], tmp_path, tmp_path / "home")
    assert r.returncode > 0, (r.returncode, r.stderr)  # an error exit, not a signal
    logged = [ln for ln in r.stdout.splitlines() if "fmi2Instantiate:" in ln]
    assert len(logged) == 1, r.stdout
    for words in ("is not on this machine", "Python 3.11 with a shared libpython and numpy",
                  "LD_PRELOAD=", "PYTHONHOME=", "PYTHONPATH=", "build --portable"):
        assert words in logged[0], (words, logged[0])


@pytest.mark.needs_tools
def test_omsimulator_runs_the_portable_bump_without_python(fmu_dir, portable, tmp_path):
    home, _ = interop.shared_tool("SFTC_OMSIMULATOR", "omsimulator")
    if home is None:
        pytest.skip("OMSimulator not found")
    normal = ssp.export("bump", "ftc", tmp_path / "bump_ftc.ssp", fmu_dir)
    mine = ssp.export("bump", "ftc", tmp_path / "bump_ftc_portable.ssp", portable)
    assert mine.stat().st_size <= 130 * MB, mine.stat().st_size
    res = interop.run_omsimulator_cli(
        mine, SIGNALS, launcher=hidden_python.launcher(tmp_path),
        env=hidden_python.environment(tmp_path / "home"))
    ours = interop.run_ours(normal, SIGNALS, algorithm="omsimulator")
    tol = dict.fromkeys(SIGNALS, 1e-9)  # as tests/interop/test_omsimulator.py
    tol["controller.F_req"] = 1e-9 * float(np.max(np.abs(ours["controller.F_req"])))
    diffs = interop.max_differences(ours, res, SIGNALS)
    assert all(diffs[s] <= tol[s] for s in SIGNALS), (diffs, tol)
    normal_oms = interop.run_omsimulator_cli(normal, SIGNALS)
    assert np.array_equal(res.data, normal_oms.data)  # the normal FMUs, bit for bit


# -- the loader's runtime policy, in a C host holding two FMUs ------------------------------


@pytest.fixture(scope="module")
def c_host(tmp_path_factory) -> Path:
    return compile_host("two_fmus", tmp_path_factory.mktemp("two_fmus"))


def _output_vr(fmu: Path) -> str:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return str(next(v.valueReference for v in md.modelVariables if v.causality == "output"))


def _two(c_host: Path, portable: Path, tmp: Path, edit_second=None, delete_first=False,
         **env: str) -> tuple[subprocess.CompletedProcess, Path]:
    """QuarterCar then RoadProfile, extracted into tmp, in the C host in the namespace."""
    a = extract(portable / "QuarterCar.fmu", tmp / "a")
    b = extract(portable / "RoadProfile.fmu", tmp / "b")
    if edit_second is not None:
        edit_second(b)
    cmd = [c_host, *(["--delete-first"] if delete_first else []),
           "QuarterCar", a, _output_vr(portable / "QuarterCar.fmu"),
           "RoadProfile", b, _output_vr(portable / "RoadProfile.fmu")]
    home = tmp / "home"
    return hidden_python.run(cmd, tmp, home, **env), home / ".cache" / "semiactive-ftc"


def _problems(stdout: str) -> list[str]:
    """Log lines of status warning (1) or worse."""
    return [ln for ln in stdout.splitlines()
            if ln.startswith("LOG ") and int(ln.split()[2]) >= 1]


def test_first_fmus_folder_deleted_before_the_second_loads(c_host, portable, tmp_path):
    r, cache = _two(c_host, portable, tmp_path, delete_first=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert not (tmp_path / "a").exists()
    assert not _problems(r.stdout), r.stdout[-3000:]
    assert r.stdout.count("OUT first") == 2 and r.stdout.count("OUT second") == 1, r.stdout
    digest = runtime_bundle.bundle().digest
    assert [p.name for p in cache.iterdir()] == [f"python-{digest}"]  # copied once, shared


def test_foreign_pythonhome_and_pythonpath_are_ignored(c_host, portable, tmp_path):
    """A PYTHONHOME whose standard library and a PYTHONPATH whose numpy would fail: the
    bundled runtime never reads them."""
    foreign = tmp_path / "foreign"
    (foreign / "lib" / "python3.11" / "encodings").mkdir(parents=True)
    (foreign / "lib" / "python3.11" / "encodings" / "__init__.py").write_text(
        "raise ImportError('the foreign PYTHONHOME was used')\n")
    (foreign / "site" / "numpy").mkdir(parents=True)
    (foreign / "site" / "numpy" / "__init__.py").write_text(
        "raise ImportError('the foreign PYTHONPATH was used')\n")
    r, _ = _two(c_host, portable, tmp_path, PYTHONHOME=str(foreign),
                PYTHONPATH=str(foreign / "site"))
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "foreign" not in r.stdout + r.stderr
    assert not _problems(r.stdout), r.stdout[-3000:]


def test_two_fmus_with_different_runtimes_one_clear_refusal(c_host, portable, tmp_path):
    """The second FMU names another runtime (its digest; the loader knows a runtime by
    it): it refuses with one message through the FMI logger, the process goes on and the
    first FMU keeps stepping; no second runtime is copied or loaded."""
    other = "f" * 64

    def other_runtime(folder: Path) -> None:
        cfg = folder / "binaries" / "linux64" / "python-runtime.txt"
        cfg.write_text(re.sub(r"(?m)^digest=.*$", f"digest={other}", cfg.read_text()))

    r, cache = _two(c_host, portable, tmp_path, edit_second=other_runtime)
    assert r.returncode == 2, (r.returncode, r.stdout[-3000:], r.stderr[-3000:])
    logged = [ln for ln in r.stdout.splitlines() if ln.startswith("LOG second")]
    assert len(logged) == 1 and REFUSAL in logged[0], r.stdout
    assert "semiactive-ftc build --portable" in logged[0]
    assert r.stdout.count("OUT first") == 2, r.stdout  # the first FMU is unharmed
    assert not (cache / f"python-{other}").exists()


@pytest.mark.skipif(not OTHER_PYTHON.is_file(),
                    reason=f"no venv with another numpy at {OTHER_PYTHON} (scripts/test.sh "
                           "creates .venv-other-numpy, or set $SFTC_OTHER_NUMPY_PYTHON)")
def test_fmpy_host_with_another_numpy_uses_its_own_python(fmu_dir, portable, tmp_path):
    driver = r"""
import json, sys
import numpy as np
from fmpy import simulate_fmu
rows = [simulate_fmu(f, stop_time=0.5, step_size=1e-3, output=["alpha_hat", "zs_hat"])
        for f in sys.argv[1:3]]
maps = {ln.split()[-1] for ln in open("/proc/self/maps") if "/" in ln.split()[-1]}
print(json.dumps({"equal": bool(np.array_equal(rows[0], rows[1])), "numpy": np.__version__,
                  "numpy_file": np.__file__, "runtime": getattr(sys, "_sftc_runtime", None),
                  "bundled": sorted(m for m in maps if "/python/lib/" in m
                                    or "semiactive-ftc/python-" in m),
                  "libpython": sorted(m for m in maps if "libpython" in m)}))
"""
    home = tmp_path / "home"
    home.mkdir()
    r = subprocess.run([str(OTHER_PYTHON), "-c", driver, str(portable / "FafeEstimator.fmu"),
                        str(fmu_dir / "FafeEstimator.fmu")], env=clean_env(HOME=str(home)),
                       capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stderr[-3000:]
    info = json.loads(r.stdout.strip().splitlines()[-1])
    assert info["numpy"] != np.__version__, info  # the host's numpy, not the bundled one
    assert Path(info["numpy_file"]).is_relative_to(OTHER_PYTHON.parent.parent), info
    assert info["runtime"] is None and info["bundled"] == [], info
    assert info["equal"], info  # the portable FMU computes what the normal one does there
    assert not (home / ".cache" / "semiactive-ftc").exists()


# -- what the FMUs carry ------------------------------------------------------------------


def test_portable_fmus_carry_their_runtime_and_its_licences(portable):
    digest = runtime_bundle.bundle().digest
    for model in ck.MODELS:
        fmu = portable / f"{model}.fmu"
        assert fmu.stat().st_size <= 25 * MB, (model, fmu.stat().st_size)
        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
            md = z.read("modelDescription.xml").decode()
            runtime = z.read("binaries/linux64/python-runtime.txt").decode()
        assert 'needsExecutionTool="false"' in md, model
        assert f"digest={digest}" in runtime.splitlines()
        assert not [ln for ln in runtime.splitlines() if "=/" in ln], runtime  # no abs paths
        assert {f"documentation/licenses/{n}" for n in
                ("license.txt", "python.txt", "numpy.txt", "pythonfmu.txt")} <= names
        prefix = runtime_bundle.PREFIX
        for lib in [ln.split("=", 1)[1] for ln in runtime.splitlines()
                    if ln.startswith(("libpython=", "preload=", "path="))]:
            assert any(n == prefix + lib or n.startswith(prefix + lib + "/") for n in names), lib
    assert portable_fmu.is_portable(portable / "QuarterCar.fmu")


def test_default_fmus_stay_small_and_need_their_execution_tool(fmu_dir):
    for model in ck.MODELS:
        fmu = fmu_dir / f"{model}.fmu"
        assert fmu.stat().st_size < 2 * MB and not portable_fmu.is_portable(fmu)
        with zipfile.ZipFile(fmu) as z:
            assert 'needsExecutionTool="true"' in z.read("modelDescription.xml").decode()


def test_platform_floor_over_every_bundled_binary(portable):
    """Every ELF file in every portable FMU: the highest glibc / libstdc++ symbol versions
    they need is what the FMU's documentation, the README and docs/portable.md state, and
    this machine meets it."""
    readme = " ".join((ROOT / "README.md").read_text().split())
    page = " ".join((ROOT / "docs" / "portable.md").read_text().split())
    machine = tuple(int(x) for x in os.confstr("CS_GNU_LIBC_VERSION").split()[1].split("."))
    for model in ck.MODELS:
        fmu = portable / f"{model}.fmu"
        fl = portable_fmu.fmu_floor(fmu)
        with zipfile.ZipFile(fmu) as z:
            elves = [n for n in z.namelist() if z.open(n).read(4) == b"\x7fELF"]
            deps = z.read("documentation/externalDependencies.txt").decode()
        assert len(elves) > 50, len(elves)
        assert portable_fmu.floor_text(fl) in " ".join(deps.split()), deps
        assert f"runs on glibc >= {fl.glibc()}: {fl.distributions()}" in readme
        assert f"runs on glibc >= {fl.glibc()}: {fl.distributions()}" in page
        assert tuple(int(x) for x in fl.glibc().split(".")) <= machine, fl


@pytest.mark.skipif(shutil.which("readelf") is None, reason="no readelf (binutils)")
def test_symbol_versions_agree_with_readelf(portable, tmp_path):
    """The ELF reader (fmus/elf_versions.py) against binutils on every binary of one FMU."""
    from fmus import elf_versions

    with zipfile.ZipFile(portable / "FafeEstimator.fmu") as z:
        for i, name in enumerate(n for n in z.namelist() if z.open(n).read(4) == b"\x7fELF"):
            path = tmp_path / f"{i}.so"
            path.write_bytes(z.read(name))
            out = subprocess.run(["readelf", "-V", "-W", str(path)], capture_output=True,
                                 text=True).stdout
            section = out[out.find(".gnu.version_r"):] if ".gnu.version_r" in out else ""
            theirs = set(re.findall(r"Name: (\S+)\s+Flags", section))
            ours = set().union(*elf_versions.needed_versions(path).values())
            assert ours == theirs, name
            dyn = subprocess.run(["readelf", "-d", "-W", str(path)], capture_output=True,
                                 text=True).stdout
            assert elf_versions.needed_libraries(path) == re.findall(
                r"\(NEEDED\)\s+Shared library: \[([^]]+)\]", dyn), name
