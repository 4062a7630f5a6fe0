"""The master fails cleanly on bad system files and FMU errors (through the CLI, as a user
meets them): one clear line, a non-zero exit, results so far kept and marked incomplete."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from master.engine.results import read_csv
from master.interop import ssp


@pytest.fixture(scope="module")
def good(tmp_path_factory, fmu_dir) -> Path:
    return ssp.export("passive_c0", "ftc", tmp_path_factory.mktemp("ssp") / "p.ssp", fmu_dir)


def _variant(good: Path, out: Path, edit=None, drop: str | None = None) -> Path:
    """A copy of ``good`` with its SSD edited by ``edit(text)`` and/or a member dropped."""
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            if info.filename == drop:
                continue
            data = zin.read(info.filename)
            if info.filename == "SystemStructure.ssd" and edit is not None:
                data = edit(data.decode()).encode()
            zout.writestr(info, data)
    return out


def _simulate(path: Path, *args: str):
    return subprocess.run([sys.executable, "-m", "master", "simulate", str(path), "--quiet",
                           *args], capture_output=True, text=True, timeout=300)


def _one_line(r) -> str:
    lines = [ln for ln in r.stderr.strip().splitlines() if not ln.startswith("[")]
    assert r.returncode != 0 and len(lines) == 1, r.stderr
    return lines[0]


def test_not_an_archive(tmp_path):
    bad = tmp_path / "bad.ssp"
    bad.write_bytes(b"PK but not really")
    assert "bad.ssp" in _one_line(_simulate(bad))


def test_broken_xml(good, tmp_path):
    bad = _variant(good, tmp_path / "x.ssp", lambda s: s[: len(s) // 2])
    assert "x.ssp" in _one_line(_simulate(bad))


def test_missing_fmu_in_archive(good, tmp_path):
    bad = _variant(good, tmp_path / "m.ssp", drop="resources/QuarterCar.fmu")
    line = _one_line(_simulate(bad))
    assert "'plant'" in line and "QuarterCar.fmu" in line and "not found" in line


def test_corrupt_fmu_in_archive(good, tmp_path):
    src = zipfile.ZipFile(good)
    out = tmp_path / "c.ssp"
    with zipfile.ZipFile(out, "w") as z:
        for info in src.infolist():
            data = src.read(info.filename)
            z.writestr(info, b"garbage" if info.filename.endswith("RoadProfile.fmu") else data)
    line = _one_line(_simulate(out))
    assert "'road'" in line and "not a readable FMU" in line


def test_unknown_connector(good, tmp_path):
    bad = _variant(good, tmp_path / "u.ssp", lambda s: s.replace(
        'endElement="plant" endConnector="zr_dot"', 'endElement="plant" endConnector="zr_ddot"'))
    line = _one_line(_simulate(bad))
    assert "'plant' has no variable 'zr_ddot'" in line


def test_causality_mismatch(good, tmp_path):
    bad = _variant(good, tmp_path / "k.ssp", lambda s: s.replace(
        'endElement="plant" endConnector="zr_dot"', 'endElement="plant" endConnector="zs"'))
    line = _one_line(_simulate(bad))
    assert "plant.zs has causality 'output', expected input" in line


def test_fmu_error_mid_run_keeps_partial_results(good, tmp_path):
    """A huge damping request leaves the plant's allowed F_req range once the bump moves the
    suspension: the plant discards the step, the run stops there."""
    bad = _variant(good, tmp_path / "e.ssp",
                   lambda s: s.replace('<ssv:Real value="2850.0" />', '<ssv:Real value="1e9" />'))
    out = tmp_path / "e.csv"
    r = _simulate(bad, "--out", str(out))
    line = _one_line(r)
    assert "instance 'plant'" in line and "fmi2DoStep returned Discard" in line
    assert "input F_req" in line and "outside the allowed range" in line
    assert "[plant] Error: input F_req" in r.stderr  # the FMU's own log line, prefixed
    assert not out.exists()  # the partial result goes beside, never in place of a result
    res = read_csv(tmp_path / "e.incomplete.csv")
    assert not res.complete and res.metadata["error"]
    t_fail = res["time"][-1]
    assert 1.0 < t_fail < 1.5 and f"t = {t_fail:g} s" in line


def test_process_exit_after_fmu_use_does_not_abort(good):
    """pythonfmu 0.7.0 frees its interpreter state twice at process exit (SIGABRT,
    "corrupted double-linked list") unless our exit handler runs first
    (fmus/slaves/base.py). Several FMUs, an error path, and a clean exit status."""
    for _ in range(3):
        r = _simulate(good, "--stop", "0.2")
        assert r.returncode == 0, r.stderr
        assert "corrupted" not in r.stderr and "double free" not in r.stderr


def _with_guid(fmu: bytes, guid: str) -> bytes:
    import io
    import re

    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(fmu)) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb'guid="[^"]*"', f'guid="{guid}"'.encode(), data, count=1)
            zout.writestr(info, data)
    return out.getvalue()


def test_guid_mismatch_is_a_clear_error(good, tmp_path):
    """A modelDescription.xml from another build: the FMU refuses to step (fmi2Discard)
    with a message naming both GUIDs; the master stops before the first step."""
    out = tmp_path / "g.ssp"
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == "resources/QuarterCar.fmu":
                data = _with_guid(data, "{00000000-0000-0000-0000-000000000000}")
            zout.writestr(info, data)
    r = _simulate(out, "--out", str(tmp_path / "g.csv"))
    line = _one_line(r)
    assert "instance 'plant'" in line and "GUID mismatch" in line
    assert "{00000000-0000-0000-0000-000000000000}" in line and "t = 0 s" in line
    assert not read_csv(tmp_path / "g.incomplete.csv").complete
