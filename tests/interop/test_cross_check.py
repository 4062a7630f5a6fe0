"""FMI cross-check artefacts: generated, valid by fmpy's repository validator, replayed."""

from __future__ import annotations

import re
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.util import read_csv, write_csv

from fmus.build import SPECS
from master.interop.cross_check import generate, replay

MODELS = [s.model for s in SPECS]


@pytest.fixture(scope="module")
def tree(fmu_dir: Path, tmp_path_factory) -> tuple[Path, list[Path]]:
    out = tmp_path_factory.mktemp("xc")
    return out, generate(out, fmu_dir)


def test_layout_and_files(tree):
    out, folders = tree
    assert [f.name for f in folders] == MODELS
    for f in folders:
        rel = f.relative_to(out).parts
        assert rel[:5] == ("fmus", "2.0", "cs", fmpy.platform, "semiactive-ftc")
        m = f.name
        names = {p.name for p in f.iterdir()}
        expected = {f"{m}.fmu", f"{m}_ref.opt", f"{m}_ref.csv", "README.md"}
        assert expected <= names
        assert (f"{m}_in.csv" in names) == (m not in ("RoadProfile", "FaultProfile"))
        opt = (f / f"{m}_ref.opt").read_text().splitlines()
        assert [line.split(",")[0] for line in opt] == ["StartTime", "StopTime", "StepSize",
                                                       "RelTol"]
        for csv in f.glob("*.csv"):
            text = csv.read_text()
            assert len(text.encode()) < 1_000_000
            header, *rows = text.splitlines()
            assert header.startswith('"time",')
            assert all(re.fullmatch(r'"[^",]+"', n) for n in header.split(","))
            t = np.array([float(r.split(",")[0]) for r in rows])
            assert t[0] == 0.0 and np.all(np.diff(t) > 0)


def test_fmpy_repository_validator_finds_no_problem(tree):
    from fmpy.cross_check.validate_vendor_repo import validate_repo

    out, _ = tree
    fmu_count, _, problems = validate_repo(str(out))
    assert fmu_count == len(MODELS)
    assert problems == []


def test_every_fmu_replays_exactly(tree):
    _, folders = tree
    for f in folders:
        r = replay(f)
        assert r["passed"], r
        assert r["fmpy_outliers"] == 0.0 and r["fmpy_problem"] is None
        assert max(r["max_rel"].values()) <= 1e-12, r


def test_fmpy_cross_check_runner_passes_every_fmu(tree, tmp_path):
    """fmpy's own cross-check (the simulate of `python -m fmpy.cross_check --simulate`)."""
    from fmpy.cross_check.cross_check import cross_check

    def simulate(options):
        inp = read_csv(options["input_filename"]) if "input_filename" in options else None
        return fmpy.simulate_fmu(filename=options["fmu_filename"], validate=False,
                                 step_size=options["step_size"],
                                 stop_time=options["stop_time"], input=inp,
                                 output=options["output_variable_names"])

    out, _ = tree
    report = tmp_path / "report.html"
    cross_check(fmus_dir=str(out / "fmus"), report=str(report), result_dir=None,
                simulate=simulate, tool_name="FMPy", tool_version=fmpy.__version__,
                skip=lambda options: False, readme=None)
    scores = re.findall(r'label (label-\w+)">(\d+) %', report.read_text())
    assert scores == [("label-success", "100")] * len(MODELS)


def _tamper(folder: Path, column: str, fraction: float, after: float) -> None:
    ref_path = folder / f"{folder.name}_ref.csv"
    ref = read_csv(str(ref_path))
    ref[column][ref["time"] > after] += fraction * np.ptp(ref[column])
    write_csv(str(ref_path), ref)


def test_tampered_reference_fails(tree, tmp_path):
    import shutil

    _, folders = tree
    by_model = {f.name: f for f in folders}
    # gross: half the signal range on the second half, caught by fmpy's band too
    gross = tmp_path / "gross" / "QuarterCar"
    shutil.copytree(by_model["QuarterCar"], gross)
    _tamper(gross, "zs", 0.5, 0.5)
    r = replay(gross)
    assert not r["passed"]
    assert r["fmpy_outliers"] > 0.1 and r["fmpy_problem"] is not None
    assert r["max_rel"]["zs"] > 0.3  # 0.5 of the original range, over the tampered one
    # subtle: 1e-6 of the range, inside fmpy's 10 % band but not our replay tolerance
    subtle = tmp_path / "subtle" / "FafeEstimator"
    shutil.copytree(by_model["FafeEstimator"], subtle)
    _tamper(subtle, "alpha_hat", 1e-6, 0.5)
    r = replay(subtle)
    assert r["fmpy_outliers"] == 0.0 and r["fmpy_problem"] is None
    assert not r["passed"]
    assert r["max_rel"]["alpha_hat"] == pytest.approx(1e-6, rel=1e-3)
