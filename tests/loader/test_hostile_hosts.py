"""The loader against what a C host may legally do (tests/c_host/hostile_host.c):

* two different FMUs instantiated at the same moment from two threads, before the process
  has any Python (each FMU's loader is its own copy: start-up is serialized process-wide);
* the first instantiation from a thread with a small stack (64 KiB: the start-up buffers
  are not on the stack);
* resource locations percent-encoded (``é``, ``%``, ``#``, space), written unencoded,
  empty or NULL: the FMU runs; a URI that names no resources folder is one refusal;
* a Python exception during instantiation: pythonfmu logs it with a NULL category, which
  the loader names (a host that makes a std::string of it, like OMSimulator, aborted).

Each run is a separate process of the host; a crash is a signal (negative return code).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from urllib.parse import quote

import pytest

from master.interop.hosts import clean_env, shared_tool
from tests.c_hosts import compile_host, extract

pytestmark = pytest.mark.interop
MODELS = ("QuarterCar", "RoadProfile")


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_host("hostile_host", tmp_path_factory.mktemp("hostile_host"))


@pytest.fixture(scope="module")
def extracted(fmu_dir, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("extracted")
    return {m: extract(fmu_dir / f"{m}.fmu", root / m) for m in MODELS}


def _run(host: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(host), *args], env=clean_env(), capture_output=True,
                          text=True, timeout=300, stdin=subprocess.DEVNULL)


def _lines(r: subprocess.CompletedProcess, head: str) -> list[str]:
    return [line for line in r.stdout.splitlines() if line.startswith(head)]


@pytest.mark.slow
def test_two_fmus_instantiated_at_once_from_two_threads(host, extracted):
    for _ in range(4):  # the unserialized start-up crashed 5 runs in 5
        r = _run(host, "threads", "QuarterCar", str(extracted["QuarterCar"]),
                 "RoadProfile", str(extracted["RoadProfile"]))
        assert r.returncode == 0, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
        assert sorted(line.split()[1] for line in _lines(r, "OK ")) == ["first", "second"]


@pytest.mark.parametrize("kib", [64, 256])
def test_first_instantiation_from_a_thread_with_a_small_stack(host, extracted, kib):
    r = _run(host, "stack", str(kib), "QuarterCar", str(extracted["QuarterCar"]))
    assert r.returncode == 0, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert _lines(r, "OK small-stack")


@pytest.fixture(scope="module")
def awkward(fmu_dir, tmp_path_factory) -> Path:
    """QuarterCar extracted under a folder named with é, %, # and a space."""
    return extract(fmu_dir / "QuarterCar.fmu",
                    tmp_path_factory.mktemp("uri") / "é 100% #1" / "QuarterCar")


@pytest.mark.parametrize("how", ["encoded", "unencoded", "localhost", "one slash", "empty",
                                 "NULL"])
def test_resource_location_runs(host, awkward, how):
    res = str(awkward / "resources")
    uri = {"encoded": "file://" + quote(res), "unencoded": "file://" + res,
           "localhost": "file://localhost" + quote(res), "one slash": "file:" + quote(res),
           "empty": "", "NULL": "NULL"}[how]
    r = _run(host, "uri", "QuarterCar", str(awkward), uri)
    assert r.returncode == 0, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert _lines(r, "OK uri")


@pytest.mark.parametrize("uri, why", [
    ("http://example.org/resources", "is not a local file URI"),
    ("file:///no/such/folder", "is not this FMU's resources folder"),
])
def test_resource_location_refused_in_one_line(host, awkward, uri, why):
    r = _run(host, "uri", "QuarterCar", str(awkward), uri)
    assert r.returncode == 2, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    errors = [line for line in _lines(r, "LOG uri 3 ") if "fmuResourceLocation" in line]
    assert len(errors) == 1 and why in errors[0] and uri in errors[0], r.stdout


def _plant_exception(folder: Path) -> Path:
    """The extracted QuarterCar in ``folder`` with an exception raised at import."""
    entry = next((folder / "resources").glob("*_fmu.py"))
    entry.write_text(entry.read_text().replace(
        "\nclass QuarterCar(", '\nraise RuntimeError("planted at import")\n\nclass QuarterCar('))
    return folder


def test_python_exception_at_instantiation_has_a_category(host, fmu_dir, tmp_path):
    folder = _plant_exception(extract(fmu_dir / "QuarterCar.fmu", tmp_path / "QuarterCar"))
    r = _run(host, "guid", "QuarterCar", str(folder), "{whatever}")
    assert r.returncode == 2, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert "ABORT" not in r.stdout
    assert any("logStatusError" in line for line in _lines(r, "LOG guid 3 ")), r.stdout
    assert "planted at import" in r.stdout


@pytest.mark.slow
def test_cli_run_under_a_temporary_folder_with_awkward_characters(fmu_dir, tmp_path):
    tmp = tmp_path / "tmp é 100% #1"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    r = subprocess.run([str(Path(sys.executable).parent / "semiactive-ftc"), "run",
                        "passive", "--fmus", str(fmu_dir), "--stop", "0.05", "--quiet",
                        "--out", str(tmp_path / "out")], env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    assert (tmp_path / "out" / "metrics.json").is_file()
    shutil.rmtree(tmp)


def _other_libpython() -> Path | None:
    """A shared libpython of another minor version than this one, if the machine has one."""
    mine = f"libpython{sys.version_info.major}.{sys.version_info.minor}.so"
    roots = [Path("/usr/lib/x86_64-linux-gnu"), Path("/usr/local/lib"),
             *Path(sys.base_prefix).parent.glob("*/lib")]  # e.g. versions beside this one
    for root in roots:
        for lib in sorted(root.glob("libpython3.*.so.1.0")):
            if not lib.name.startswith(mine) and "m.so" not in lib.name:
                return lib
    return None


OTHER = _other_libpython()


@pytest.mark.skipif(OTHER is None, reason="no shared libpython of another Python version")
def test_a_host_holding_another_python_version_is_told_so(host, extracted):
    env = {**clean_env(), "LD_PRELOAD": str(OTHER)}
    r = subprocess.run([str(host), "uri", "QuarterCar", str(extracted["QuarterCar"]), ""],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    (line,) = [x for x in _lines(r, "LOG uri 3 ") if "fmi2Instantiate" in x]
    assert "this FMU runs its model in Python 3.11" in line and str(OTHER) in line
    assert "No module named" not in r.stdout  # it said numpy was missing


OMS, OMS_WHERE = shared_tool("SFTC_OMSIMULATOR", "omsimulator")


@pytest.mark.needs_tools
@pytest.mark.skipif(OMS is None, reason=f"OMSimulator not found: {OMS_WHERE}")
def test_omsimulator_survives_a_python_exception_at_instantiation(fmu_dir, tmp_path):
    """OMSimulator made a std::string of the NULL category and aborted (exit 134)."""
    from master.interop import ssp

    fmus = tmp_path / "fmus"
    fmus.mkdir()
    for f in fmu_dir.glob("*.fmu"):
        shutil.copy2(f, fmus)
    folder = _plant_exception(extract(fmu_dir / "QuarterCar.fmu", tmp_path / "QuarterCar"))
    (fmus / "QuarterCar.fmu").unlink()
    shutil.make_archive(str(fmus / "QuarterCar"), "zip", folder)
    (fmus / "QuarterCar.zip").rename(fmus / "QuarterCar.fmu")
    archive = ssp.export("passive_c0", "ftc", tmp_path / "planted.ssp", fmus)
    work = tmp_path / "work"
    work.mkdir()
    r = subprocess.run([str(OMS / "bin" / "OMSimulator"), str(archive), "--stopTime=0.01",
                        "--stepSize=0.001", f"--tempDir={work}", "--resultFile=r.csv"],
                       cwd=work, env=clean_env(), capture_output=True, text=True, timeout=300)
    text = r.stdout + r.stderr
    assert r.returncode == 1, (r.returncode, text[-3000:])  # a failed run, not an abort
    assert "planted at import" in text and "basic_string" not in text
