"""Untrusted SSP archives: nothing read or unpacked outside the archive, no zip bomb, a
malformed parameter file in one line."""

from __future__ import annotations

import io
import os
import re
import zipfile

from master.interop import ssp
from tests.ssp_archives import cli, one_line, rewrite

# -- untrusted archives ---------------------------------------------------------------------

def test_fmu_source_outside_the_archive_is_refused(passive_ssp, tmp_path):
    outside = tmp_path / "QuarterCar.fmu"
    with zipfile.ZipFile(passive_ssp) as z:
        outside.write_bytes(z.read("resources/QuarterCar.fmu"))
    for source in ("../QuarterCar.fmu", str(outside)):
        bad = rewrite(passive_ssp, tmp_path / "o.ssp", lambda s, src=source: s.replace(
            'source="resources/QuarterCar.fmu"', f'source="{src}"'))
        line = one_line(cli("simulate", str(bad), "--quiet"))
        assert "component 'plant': source" in line and ("outside" in line or "inside" in line)


def test_parameter_file_outside_the_archive_is_refused(tmp_path, fmu_dir):
    arch = ssp.export("passive_c0", "ftc", tmp_path / "s.ssp", fmu_dir, bindings="ssv")
    with zipfile.ZipFile(arch) as z:
        ssv = next(n for n in z.namelist() if n.endswith(".ssv"))
    bad = rewrite(arch, tmp_path / "o.ssp", lambda s: s.replace(f'source="{ssv}"',
                                                                 'source="../../evil.ssv"'))
    assert "points outside the system's folder" in one_line(cli("simulate", str(bad),
                                                                  "--quiet"))


def test_malformed_parameter_file_is_one_line(tmp_path, fmu_dir):
    arch = ssp.export("passive_c0", "ftc", tmp_path / "s.ssp", fmu_dir, bindings="ssv")
    with zipfile.ZipFile(arch) as z:
        ssv = next(n for n in z.namelist() if n.endswith(".ssv"))
    bad = rewrite(arch, tmp_path / "m.ssp", members={ssv: b"<ssv:ParameterSet"})
    assert "not valid XML" in one_line(cli("simulate", str(bad), "--quiet"))


def _edit_fmu_md(fmu: bytes, edit) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(fmu)) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zout.writestr(info, data)
    return out.getvalue()


def test_model_identifier_pointing_outside_the_fmu_is_refused(passive_ssp, tmp_path):
    evil = lambda fmu: _edit_fmu_md(fmu, lambda s: re.sub(  # noqa: E731
        r'modelIdentifier="RoadProfile"', 'modelIdentifier="../../../tmp/evil"', s))
    bad = rewrite(passive_ssp, tmp_path / "m.ssp", members={"resources/RoadProfile.fmu": evil})
    line = one_line(cli("simulate", str(bad), "--quiet"))
    assert "modelIdentifier '../../../tmp/evil' is not a C identifier" in line


def test_zip_bomb_and_entry_flood_are_refused_before_unpacking(passive_ssp, tmp_path):
    bomb = rewrite(passive_ssp, tmp_path / "b.ssp",
                   members={"resources/zeros.bin": bytes(3 * 2**20)})
    assert bomb.stat().st_size < passive_ssp.stat().st_size + 2**16  # 3 MiB compress to little
    line = one_line(cli("simulate", str(bomb), "--quiet", "--max-archive-mb", "2"))
    assert "unpacks to" in line and "--max-archive-mb" in line
    line = one_line(cli("simulate", str(passive_ssp), "--quiet", "--max-archive-entries", "3"))
    assert "entries, more than the limit of 3" in line


def test_an_entry_outside_the_archive_is_refused(passive_ssp, tmp_path):
    bad = rewrite(passive_ssp, tmp_path / "z.ssp", members={"../escaped.txt": b"x"})
    assert "points outside the archive" in one_line(cli("simulate", str(bad), "--quiet"))
    assert not (tmp_path / "escaped.txt").exists()


def _add_to_fmu(fmu: bytes, name: str, data: bytes) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(fmu)) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            zout.writestr(info, zin.read(info.filename))
        zout.writestr(name, data, compress_type=zipfile.ZIP_DEFLATED)
    return out.getvalue()


def test_zip_bomb_inside_an_fmu_of_the_archive_is_refused_before_unpacking(passive_ssp,
                                                                          tmp_path):
    """The archive (2.9 MiB) is within its limit; its FMUs unpack to 2.1 MiB plus 3."""
    bomb = rewrite(passive_ssp, tmp_path / "f.ssp", members={
        "resources/RoadProfile.fmu": lambda fmu: _add_to_fmu(fmu, "resources/zeros.bin",
                                                            bytes(3 * 2**20))})
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    r = cli("simulate", str(bomb), "--quiet", "--max-archive-mb", "4",
            env={**os.environ, "TMPDIR": str(tmp)})
    line = one_line(r)
    assert "RoadProfile.fmu: the FMUs unpack to" in line and "--max-archive-mb" in line
    assert list(tmp.iterdir()) == []  # nothing left behind
