"""A run with --set says what it ran: in its folder, its JSONs, metrics and figures."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from PIL import Image

from master.engine.results import read_csv

README_POINT = ["--set", "road.speed=60", "--set", "fault.alpha0=0.7"]
HEALTHY = ("nominal_healthy", "ftc_healthy", "passive_c0_healthy")


@pytest.fixture(scope="module")
def variant(tmp_path_factory, fmu_dir):
    """``run bump --set road.speed=60 --set fault.alpha0=0.7`` (the README's example) in a
    folder that already holds the paper's ``results/bump/``."""
    cwd = tmp_path_factory.mktemp("user")
    paper = cwd / "results" / "bump"
    paper.mkdir(parents=True)
    (paper / "metrics.json").write_text("the paper's results\n")
    r = subprocess.run([sys.executable, "-m", "master", "run", "bump", "--fmus",
                        str(fmu_dir.resolve()), "--quiet", *README_POINT], cwd=cwd,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    return cwd, r.stdout


@pytest.mark.slow
def test_the_paper_results_are_untouched_and_the_variant_has_its_folder(variant):
    cwd, stdout = variant
    assert [p.name for p in (cwd / "results" / "bump").iterdir()] == ["metrics.json"]
    assert (cwd / "results" / "bump" / "metrics.json").read_text() == "the paper's results\n"
    out = cwd / "results" / "bump_fault.alpha0=0.7_road.speed=60"
    assert (out / "metrics.json").is_file()
    lines = stdout.strip().splitlines()
    assert len(lines) == 5 and lines[-1].startswith(f"results in {out.relative_to(cwd)}/")
    assert "--set road.speed=60 fault.alpha0=0.7" in lines[0]


@pytest.mark.slow
def test_every_json_records_scenario_overrides_and_start_values(variant):
    cwd, _ = variant
    out = cwd / "results" / "bump_fault.alpha0=0.7_road.speed=60"
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["scenario"] == "bump" and doc["configuration"] == "paper"
    assert doc["overrides"] == ["road.speed=60", "fault.alpha0=0.7"]
    assert doc["command"].endswith("--set road.speed=60 --set fault.alpha0=0.7")
    for name in doc["runs"]:
        meta = json.loads((out / f"{name}.json").read_text())
        assert meta["scenario"] == "bump" and meta["run"] == name
        assert meta["overrides_given"] == ["road.speed=60", "fault.alpha0=0.7"]
        want = {"road.speed": 60.0} if name in HEALTHY else {"road.speed": 60.0,
                                                              "fault.alpha0": 0.7}
        assert meta["overrides"] == want, name
        assert meta["start_values"]["road.speed"] == 60.0
        assert doc["setup"][name]["overrides"] == want
        # start values equal to the FMU's default are not listed
        assert "road.bump_height" not in meta["start_values"]
    assert json.loads((out / "nominal.json").read_text())["start_values"][
        "controller.fault_tolerant"] is False
    head = (out / "metrics.md").read_text().split("## Metrics")[0]
    assert "semiactive-ftc run bump --fmus " in head
    assert "--set road.speed=60 --set fault.alpha0=0.7\n" in head
    assert "| ftc_healthy | LPV-FTC, alpha = 1 | `road.speed=60` |" in head


@pytest.mark.slow
def test_healthy_runs_stay_healthy_and_the_faulty_ones_get_the_fault(variant):
    cwd, _ = variant
    out = cwd / "results" / "bump_fault.alpha0=0.7_road.speed=60"
    for name in json.loads((out / "metrics.json").read_text())["runs"]:
        alpha = set(read_csv(out / f"{name}.csv")["fault.alpha"].tolist())
        assert alpha == ({1.0} if name in HEALTHY else {0.7}), name
    nominal = read_csv(out / "nominal.csv")["plant.zs"]
    healthy = read_csv(out / "nominal_healthy.csv")["plant.zs"]
    assert abs(nominal - healthy).max() > 1e-4


@pytest.mark.slow
def test_figure_titles_carry_the_speed_and_the_fault_used(variant):
    cwd, _ = variant
    out = cwd / "results" / "bump_fault.alpha0=0.7_road.speed=60"
    text = {f.name: Image.open(f).text for f in out.glob("*.png")}
    assert len(text) == 7
    for name, t in text.items():
        assert "60 km/h" in t["Title"], (name, t)
        assert "30 km/h" not in t["Title"] + t["Description"], name
        assert "0.5" not in t["Title"] + t["Description"], name
        assert "Fig." not in t["Title"] + t["Description"], name  # not the paper's figure
    fig5 = text["fig5_alpha_hat.png"]["Description"]
    assert "30 % oil leak, alpha = 0.7" in fig5 and "healthy damper, alpha = 1" in fig5
    assert "alpha = 0.7" in text["fig6_zs.png"]["Title"]
    assert "difference LPV-FTC - LPV nominal" in text["fig6_zs.png"]["Description"]
    assert "alpha = 1" in text["healthy.png"]["Title"]
