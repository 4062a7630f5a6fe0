"""`semiactive-ftc plot`: any result CSV, units from the FMUs, atomic PNG writes."""

from __future__ import annotations

import os
import struct
import zipfile

import numpy as np
import pytest

from master.app import plot_csv
from master.app.cli import main
from master.engine import results

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _result_csv(path, names, columns, metadata=None):
    t = np.linspace(0.0, 1.0, 101)
    table = np.column_stack([t] + [f(t) for f in columns])
    res = results.Result.from_table(names, table, metadata or {"complete": True})
    return results.write(res, path)


@pytest.fixture()
def csv(tmp_path):
    return _result_csv(
        tmp_path / "run.csv",
        ["plant.zs", "plant.zdef_dot", "estimator.alpha_hat", "fault.alpha", "mystery.x",
         "controller.F_req"],
        [np.sin, np.cos, lambda t: 1 - 0.5 * t, lambda t: 0.5 + 0 * t, np.exp,
         lambda t: 100 * t])


def test_units_come_from_the_fmus(fmu_dir):
    units = plot_csv.units_from_fmus(fmu_dir)
    assert units["zs"] == "m" and units["zdef_dot"] == "m/s" and units["F_req"] == "N"
    assert units["alpha_hat"] == "1" and units["zs_ddot"] == "m/s2"
    assert plot_csv.units_from_fmus(fmu_dir / "nonexistent") == {}


def _fake_fmu(path, unit):
    xml = ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" '
           f'modelName="{path.stem}" guid="{{0}}"><CoSimulation modelIdentifier="{path.stem}"/>'
           '<ModelVariables><ScalarVariable name="x" valueReference="0" causality="output">'
           f'<Real unit="{unit}"/></ScalarVariable><ScalarVariable name="{path.stem}_y" '
           'valueReference="1" causality="output"><Real unit="N"/></ScalarVariable>'
           '</ModelVariables><ModelStructure/></fmiModelDescription>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", xml)


def test_a_name_declared_with_two_units_gets_none(tmp_path):
    _fake_fmu(tmp_path / "A.fmu", "m")
    _fake_fmu(tmp_path / "B.fmu", "s")
    units = plot_csv.units_from_fmus(tmp_path)
    assert "x" not in units and units["A_y"] == "N"


def test_default_selection_drops_constants_and_groups_by_unit(csv, fmu_dir):
    res = results.read_csv(csv)
    chosen, left_out = plot_csv.select(res.names[1:], None, [res])
    assert "fault.alpha" not in chosen and left_out == 0
    panels = plot_csv.groups(chosen, plot_csv.units_from_fmus(fmu_dir))
    assert panels == [("m", ["plant.zs"]), ("m/s", ["plant.zdef_dot"]),
                      ("1", ["estimator.alpha_hat"]), (plot_csv.UNKNOWN, ["mystery.x"]),
                      ("N", ["controller.F_req"])]


def test_default_selection_is_capped(monkeypatch):
    monkeypatch.setattr(plot_csv, "MAX_DEFAULT", 2)
    res = results.Result.from_table(["a.x", "a.y", "a.z"], np.array([[0, 1, 2, 3], [1, 2, 3, 4]],
                                                                   dtype=float), {})
    assert plot_csv.select(res.names[1:], None, [res]) == (["a.x", "a.y"], 1)


def test_patterns_select_and_unknown_ones_are_named(csv):
    names = results.read_csv(csv).names[1:]
    assert plot_csv.select(names, ["plant.*", "estimator.alpha_hat,fault.alpha"]) == (
        ["plant.zs", "plant.zdef_dot", "estimator.alpha_hat", "fault.alpha"], 0)
    with pytest.raises(ValueError, match=r"--vars 'plant\.nope' matches no column; the "
                       r"columns are: plant\.zs"):
        plot_csv.select(names, ["plant.nope"])


def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    return struct.unpack(">II", data[16:24])


def test_cli_writes_a_png_beside_the_csv_readable_by_all(csv, capsys):
    assert main(["plot", str(csv)]) == 0
    png = csv.with_suffix(".png")
    assert capsys.readouterr().out.strip() == str(png)
    w, h = _png_size(png)
    assert w > 500 and h > 5 * 200  # five unit panels
    umask = os.umask(0)
    os.umask(umask)
    assert png.stat().st_mode & 0o777 == 0o666 & ~umask
    assert sorted(p.name for p in csv.parent.iterdir()) == ["run.csv", "run.json", "run.png"]


def test_cli_overlays_several_files_and_makes_the_out_folder(tmp_path, csv):
    other = _result_csv(tmp_path / "other.csv", ["plant.zs"], [np.cos])
    out = tmp_path / "new" / "cmp.png"
    assert main(["plot", str(csv), str(other), "--vars", "plant.zs", "--out", str(out)]) == 0
    assert _png_size(out)[0] > 500


def test_a_symlink_at_the_output_is_replaced_not_written_through(tmp_path, csv):
    target = tmp_path / "precious.png"
    target.write_bytes(b"keep me")
    link = tmp_path / "fig.png"
    link.symlink_to(target)
    assert main(["plot", str(csv), "--out", str(link)]) == 0
    assert target.read_bytes() == b"keep me"
    assert not link.is_symlink() and _png_size(link)[0] > 0


def test_bad_input_is_one_clear_line(tmp_path, csv, capsys):
    assert main(["plot", str(csv), "--vars", "plant.nope"]) == 1
    err = capsys.readouterr().err
    assert "plant.nope" in err and "matches no column" in err
    assert main(["plot", str(tmp_path / "missing.csv")]) == 1
    err = capsys.readouterr().err
    assert err == f"semiactive-ftc: {tmp_path / 'missing.csv'}: no such file\n"
    (tmp_path / "junk.csv").write_text("time,plant.zs\n1,2,3\nnot,numbers\n")
    assert main(["plot", str(tmp_path / "junk.csv")]) == 1
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "junk.csv: not a result CSV" in err
    assert not list(tmp_path.glob(".*.png"))  # no temporary file left behind


def test_an_incomplete_result_still_plots(tmp_path):
    csv = _result_csv(tmp_path / "partial.csv", ["plant.zs"], [np.sin],
                      {"complete": False, "error": "plant: fmi2DoStep returned Discard"})
    assert plot_csv.plot([csv]) == tmp_path / "partial.png"


def test_a_figure_in_a_run_results_folder_says_the_next_run_replaces_it(csv, capsys):
    assert main(["plot", str(csv)]) == 0
    assert "result set" not in capsys.readouterr().err
    (csv.parent / "metrics.json").write_text("{}")
    assert main(["plot", str(csv)]) == 0
    err = capsys.readouterr().err
    assert f"{csv.parent}/ is a run's result set" in err and "--out" in err


@pytest.mark.parametrize("text", ["a,b\n1,2\n", "time,plant.zs\n", "time\n0\n"])
def test_a_csv_that_is_no_result_is_one_line_naming_it(tmp_path, text):
    from fmus.errors import InputError
    from master.app.plot_csv import read

    bad = tmp_path / "x.csv"
    bad.write_text(text)
    with pytest.raises(InputError, match=r"x\.csv: not a result CSV"):
        read(bad)
