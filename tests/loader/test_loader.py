"""The FMUs' loader (fmus/loader/sftc_loader.c, binaries/linux64/<model>.so).

* Python hosts keep their own interpreter: in this project's Python (shared libpython)
  and in Debian's /usr/bin/python3.11 (libpython linked into the executable, which exports
  the C API) the process maps no libpython but its own after running the bump system.
* A host without Python gets the recorded one; where that Python, its standard library or
  numpy is missing, fmi2Instantiate fails with one message through the FMI logger and on
  stderr naming what is missing and how to fix it: a normal failure, never a crash.

Debian's system Python: ``$SFTC_SYSTEM_PYTHON`` (a python of a venv made from
/usr/bin/python3.11 with fmpy and numpy), else ``.venv-system/bin/python``, which
scripts/test.sh creates.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmus.build import PLATFORM, REAL_LIBRARY_SUFFIX, RUNTIME_FILE, runtime_config
from master.interop import hosts as interop
from master.interop import ssp
from master.interop.hosts import ROOT, clean_env, shared_tool

FMUSIM, FMUSIM_WHERE = shared_tool("SFTC_FMUSIM", "fmi-checkers/fmusim")
SYSTEM_PYTHON = Path(os.environ.get("SFTC_SYSTEM_PYTHON")
                     or ROOT / ".venv-system" / "bin" / "python")
SIGNALS = ["plant.zs", "plant.zdef", "estimator.alpha_hat"]
pytestmark = pytest.mark.interop  # Python hosts other than this one, C hosts

# Runs the bump archive with fmpy's simulate_ssp in the Python that executes it, then
# lists the libpython files mapped into that process.
DRIVER = r"""
import json, sys
sys.path.insert(0, sys.argv[3])
import numpy as np
from fmpy.ssp.simulation import simulate_ssp
from master.interop.ssp import fmpy_parameter_set
r = simulate_ssp(sys.argv[1], stop_time=6, step_size=1e-3,
                 parameter_set=fmpy_parameter_set(sys.argv[1]))
np.save(sys.argv[2], np.column_stack([r["time"]] + [r[s] for s in sys.argv[4:]]))
maps = {line.split()[-1] for line in open("/proc/self/maps") if "libpython" in line}
print(json.dumps({"libpython": sorted(maps), "executable": sys.executable}))
"""


@pytest.fixture(scope="module")
def bump(fmu_dir, tmp_path_factory) -> Path:
    return ssp.export("bump", "ftc", tmp_path_factory.mktemp("loader") / "bump_ftc.ssp",
                      fmu_dir)


@pytest.fixture(scope="module")
def jacobi(bump):
    return interop.run_ours(bump, SIGNALS, algorithm="jacobi")


def _python_host(python: Path, bump: Path, tmp: Path) -> tuple[dict, np.ndarray]:
    out = tmp / "rows.npy"
    r = subprocess.run([str(python), "-c", DRIVER, str(bump), str(out), str(ROOT), *SIGNALS],
                       env=clean_env(), capture_output=True, text=True, timeout=600,
                       stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1]), np.load(out)


def _agrees(rows: np.ndarray, ours) -> None:
    n = len(rows)
    assert n == 6000
    for i, s in enumerate(SIGNALS):  # fmpy's row t holds the values at t + h
        assert np.max(np.abs(rows[:, i + 1] - ours[s][1:n + 1])) <= 1e-9, s


def test_project_python_keeps_its_own_runtime(bump, jacobi, tmp_path):
    info, rows = _python_host(Path(sys.executable), bump, tmp_path)
    import sysconfig
    own = Path(sysconfig.get_config_var("LIBDIR")).resolve()
    assert len(info["libpython"]) == 1 and Path(info["libpython"][0]).parent == own, info
    _agrees(rows, jacobi)


@pytest.mark.skipif(not SYSTEM_PYTHON.is_file(),
                    reason=f"no Debian system-Python venv at {SYSTEM_PYTHON} (scripts/test.sh "
                           "creates .venv-system from /usr/bin/python3.11, or set "
                           "$SFTC_SYSTEM_PYTHON)")
def test_debian_static_python_loads_no_libpython(bump, jacobi, tmp_path):
    """/usr/bin/python3.11 has the C API in its executable: loading the recorded
    libpython as well would give two interpreters in one process."""
    info, rows = _python_host(SYSTEM_PYTHON, bump, tmp_path)
    assert info["libpython"] == [], info
    _agrees(rows, jacobi)


def _with_runtime(fmu: Path, dst: Path, edit) -> Path:
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == f"binaries/{PLATFORM}/{RUNTIME_FILE}":
                data = edit(data.decode()).encode()
            zout.writestr(info, data)
    return dst


def _lines(text: str, key: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.startswith(f"{key}=")]


# What a user who got the FMU from someone else can do on their machine (the loader's
# RUNTIME_HELP): which Python, the variables with an example, the portable build.
ELSEWHERE = ["Python 3.11 with a shared libpython and numpy", "LD_PRELOAD=", "PYTHONHOME=",
             "PYTHONPATH=", "semiactive-ftc build --portable"]


def _site_packages(folder: str):
    return lambda t: "\n".join(ln for ln in t.splitlines()
                               if not ln.startswith("sitepackages=")) + f"\nsitepackages={folder}\n"


BROKEN = {
    "no libpython": (lambda t: t.replace("libpython=", "libpython=/nonexistent"),
                     ["this FMU runs its model in Python 3.11 with numpy, and the Python it "
                      "was built with is not on this machine (/nonexistent", *ELSEWHERE]),
    "no standard library": (lambda t: t.replace("home=", "home=/nonexistent"),
                            ["the standard library of Python", "is missing", *ELSEWHERE]),
    "no site-packages": (_site_packages("/nonexistent"),
                         ["numpy cannot be imported", "site-packages recorded at build",
                          "are not on this machine", *ELSEWHERE]),
    "no numpy": (_site_packages("/"),
                 ["numpy cannot be imported", "No module named 'numpy'",
                  "-m pip install numpy"]),
}


@pytest.mark.needs_tools
@pytest.mark.skipif(FMUSIM is None, reason=f"fmusim not found: {FMUSIM_WHERE}")
@pytest.mark.parametrize("case", sorted(BROKEN))
def test_missing_python_pieces_fail_cleanly_in_a_c_host(fmu_dir, tmp_path, case):
    edit, expected = BROKEN[case]
    fmu = _with_runtime(fmu_dir / "PassiveDamper.fmu", tmp_path / "PassiveDamper.fmu", edit)
    r = subprocess.run([str(FMUSIM), "--interface-type", "cs", "--stop-time", "0.01",
                        "--log-level", "error", str(fmu)], env=clean_env(),
                       capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert r.returncode > 0, (r.returncode, r.stderr)  # an error exit, not a signal
    # one message through the FMI logger (fmusim prints it on stdout) ...
    logged = [ln for ln in r.stdout.splitlines() if "fmi2Instantiate:" in ln]
    assert len(logged) == 1 and all(e in logged[0] for e in expected), r.stdout
    # ... and the same on stderr
    err = [ln for ln in r.stderr.splitlines() if "fmi2Instantiate failed:" in ln]
    assert len(err) == 1 and all(e in err[0] for e in expected), r.stderr


def test_fmu_layout_and_recorded_runtime(fmu_dir):
    """linux64 only: the loader, pythonfmu's library beside it, the recorded runtime."""
    with zipfile.ZipFile(fmu_dir / "QuarterCar.fmu") as z:
        binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
        runtime = z.read(f"binaries/{PLATFORM}/{RUNTIME_FILE}").decode()
    assert binaries == [f"binaries/{PLATFORM}/QuarterCar{REAL_LIBRARY_SUFFIX}",
                        f"binaries/{PLATFORM}/QuarterCar.so",
                        f"binaries/{PLATFORM}/{RUNTIME_FILE}"]
    assert runtime == runtime_config()
    lib = _lines(runtime, "libpython")[0].split("=", 1)[1]
    assert Path(lib).is_file() and "libpython3" in lib
    assert any(Path(p.split("=", 1)[1], "numpy").is_dir()
               for p in _lines(runtime, "sitepackages"))
