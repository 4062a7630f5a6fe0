"""Bad system files through the command line, as a user meets them: one clear line naming
the archive, the instance or the connector, a non-zero exit."""

from __future__ import annotations

import zipfile

from tests.ssp_archives import one_line, rewrite, simulate_cli


def test_not_an_archive(tmp_path):
    bad = tmp_path / "bad.ssp"
    bad.write_bytes(b"PK but not really")
    assert "bad.ssp" in one_line(simulate_cli(bad))


def test_broken_xml(passive_ssp, tmp_path):
    bad = rewrite(passive_ssp, tmp_path / "x.ssp", lambda s: s[: len(s) // 2])
    assert "x.ssp" in one_line(simulate_cli(bad))


def test_missing_fmu_in_archive(passive_ssp, tmp_path):
    bad = rewrite(passive_ssp, tmp_path / "m.ssp", drop=("resources/QuarterCar.fmu",))
    line = one_line(simulate_cli(bad))
    assert "'plant'" in line and "QuarterCar.fmu" in line and "not found" in line


def test_corrupt_fmu_in_archive(passive_ssp, tmp_path):
    src = zipfile.ZipFile(passive_ssp)
    out = tmp_path / "c.ssp"
    with zipfile.ZipFile(out, "w") as z:
        for info in src.infolist():
            data = src.read(info.filename)
            z.writestr(info, b"garbage" if info.filename.endswith("RoadProfile.fmu") else data)
    line = one_line(simulate_cli(out))
    assert "'road'" in line and "not a readable FMU" in line


def test_unknown_connector(passive_ssp, tmp_path):
    bad = rewrite(passive_ssp, tmp_path / "u.ssp", lambda s: s.replace(
        'endElement="plant" endConnector="zr_dot"', 'endElement="plant" endConnector="zr_ddot"'))
    line = one_line(simulate_cli(bad))
    assert "'plant' has no variable 'zr_ddot'" in line


def test_causality_mismatch(passive_ssp, tmp_path):
    bad = rewrite(passive_ssp, tmp_path / "k.ssp", lambda s: s.replace(
        'endElement="plant" endConnector="zr_dot"', 'endElement="plant" endConnector="zs"'))
    line = one_line(simulate_cli(bad))
    assert "plant.zs has causality 'output', expected input" in line
