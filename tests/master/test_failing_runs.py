"""FMU errors during a run through the command line: one clear line, a non-zero exit, the
results so far kept beside and marked incomplete; a clean process exit after FMU use."""

from __future__ import annotations

import zipfile

import pytest

from master.engine.results import read_csv
from tests.ssp_archives import one_line, rewrite, simulate_cli


def test_fmu_error_mid_run_keeps_partial_results(passive_ssp, tmp_path):
    """A huge damping request leaves the plant's allowed F_req range once the bump moves the
    suspension: the plant discards the step, the run stops there."""
    bad = rewrite(passive_ssp, tmp_path / "e.ssp",
                   lambda s: s.replace('<ssv:Real value="2850.0" />', '<ssv:Real value="1e9" />'))
    out = tmp_path / "e.csv"
    r = simulate_cli(bad, "--out", str(out))
    line = one_line(r)
    assert "instance 'plant'" in line and "fmi2DoStep returned Discard" in line
    assert "input F_req" in line and "outside the allowed range" in line
    assert "[plant] Error: input F_req" in r.stderr  # the FMU's own log line, prefixed
    assert not out.exists()  # the partial result goes beside, never in place of a result
    res = read_csv(tmp_path / "e.incomplete.csv")
    assert not res.complete and res.metadata["error"]
    t_fail = res["time"][-1]
    assert 1.0 < t_fail < 1.5 and f"t = {t_fail:g} s" in line


@pytest.mark.slow
def test_process_exit_after_fmu_use_does_not_abort(passive_ssp):
    """pythonfmu 0.7.0 frees its interpreter state twice at process exit (SIGABRT,
    "corrupted double-linked list") unless our exit handler runs first
    (fmus/slaves/base.py). Several FMUs, an error path, and a clean exit status."""
    for _ in range(3):
        r = simulate_cli(passive_ssp, "--stop", "0.2")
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


def test_guid_mismatch_is_a_clear_error(passive_ssp, tmp_path):
    """A modelDescription.xml from another build: the FMU refuses to step (fmi2Discard)
    with a message naming both GUIDs; the master stops before the first step."""
    out = tmp_path / "g.ssp"
    with zipfile.ZipFile(passive_ssp) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == "resources/QuarterCar.fmu":
                data = _with_guid(data, "{00000000-0000-0000-0000-000000000000}")
            zout.writestr(info, data)
    r = simulate_cli(out, "--out", str(tmp_path / "g.csv"))
    line = one_line(r)
    assert "instance 'plant'" in line and "GUID mismatch" in line
    assert "{00000000-0000-0000-0000-000000000000}" in line and "t = 0 s" in line
    assert not read_csv(tmp_path / "g.incomplete.csv").complete
