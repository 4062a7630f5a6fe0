"""The benchmark section of a sweep's summary: J and changes against passive c0, what FTC
adds, the Pareto front; the benchmark spec."""

from __future__ import annotations

import json

import pytest

from master.scenarios.modes import BASELINE_MODES, MODES
from master.sweep import benchmark
from master.sweep.spec import load, points
from tests.paths import ROOT

C0 = {"rms_zs_ddot": 1.0, "peak_zdef": 0.02, "rms_F_tire": 100.0, "wk_rms_zs_ddot": 0.5,
      "rms_tyre_load": 0.03, "travel_used": 0.25}


def _row(point: int, mode: str, scale: float, alpha: float = 1.0, road="bump 3 cm"):
    r = {k: v * scale for k, v in C0.items()}
    r.update(point=point, mode=mode, status="ok", road=road, stop=6.0,
             params=json.dumps({"fault.alpha0": alpha, "fault.shape": 1, "road.name": road}))
    return r


def _faulty(r):
    return json.loads(r["params"])["fault.alpha0"] < 1.0


def _rows():
    rows = []
    for point, alpha in ((0, 1.0), (1, 0.5)):
        # the leaking c0 car of the faulty point is not J's reference: the healthy one is
        rows += [_row(point, "passive-c0", 1.0 if alpha == 1.0 else 1.3, alpha),
                 _row(point, "nominal", 0.9, alpha),
                 _row(point, "ftc", 0.85 if alpha < 1 else 0.9, alpha),
                 _row(point, "skyhook", 0.95, alpha),
                 _row(point, "skyhook-ftc", 0.97 if alpha < 1 else 0.95, alpha)]
    return rows


def test_j_and_changes_against_the_healthy_c0_car():
    pts = benchmark._points(_rows(), _faulty)
    faulty = next(m for m, f in pts if f)
    assert faulty["passive-c0"]["point"] == 0  # the healthy point's c0 run, same road
    assert benchmark.value(faulty, "ftc", "J") == pytest.approx(0.85)
    healthy = next(m for m, f in pts if not f)
    assert benchmark.value(healthy, "nominal", "J") == pytest.approx(0.9)
    assert benchmark.value(healthy, "skyhook", "wk_rms_zs_ddot") == pytest.approx(-5.0)
    assert benchmark.value(healthy, "lq", "J") is None
    table = "\n".join(benchmark.metric_table(pts, "J"))
    assert "| LPV | 0.900 / 0.900 | 0.900 / 0.900 | 0.900 / 0.900 | 0.850 / 0.850 |" in table
    assert "lq" not in table  # no runs: no row


def test_ftc_harm_counts_the_points_above_the_bound():
    lines = "\n".join(benchmark.ftc_harm(benchmark._points(_rows(), _faulty)))
    assert "| skyhook | 1.0211 | 1.0211 | 1 | 1 |" in lines
    assert "| LPV | 0.9444 | 0.9444 | 0 | 1 |" in lines


def test_best_counts_and_front():
    lines = benchmark.best_counts(benchmark._points(_rows(), _faulty))
    assert lines[0].endswith("ftc 1")
    assert benchmark.front({"a": (0, 0), "b": (1, -1), "c": (1, 1)}) == {"a", "b"}


def test_section_writes_a_pareto_figure_per_road(tmp_path):
    rows = _rows() + [_row(p, m, s, a, "ISO C") for p, a in ((2, 0.5), (3, 1.0)) for m, s in
                      (("passive-c0", 1.0), ("nominal", 0.9), ("skyhook", 0.8))]
    spec = load(ROOT / "sweeps" / "benchmark.toml")
    lines = benchmark.section(rows, spec, tmp_path, _faulty)
    assert (tmp_path / "figures" / "pareto_bump_3_cm.png").is_file()
    assert (tmp_path / "figures" / "pareto_ISO_C.png").is_file()
    assert any("Pareto front" in line for line in lines)


def test_the_benchmark_spec_runs_every_law_with_and_without_ftc():
    spec = load(ROOT / "sweeps" / "benchmark.toml")
    assert set(BASELINE_MODES) | {"ftc", "nominal", "passive-c0"} == set(spec.modes)
    assert set(spec.modes) <= set(MODES)
    pts = points(spec)
    assert all(p.config == "realistic" for p in pts)
    assert len(pts) == 60
    # the held-out rows: road and sensor seeds 101-120 (the baselines were tuned on the 3 cm
    # bump at 50 km/h and road seed 1, the LPV law and the estimator on seeds 1-20)
    assert all(101 <= p.params["road.seed"] == p.params["sensors.seed"] <= 120 for p in pts)
    assert not any(p.labels["road"] == "bump 3 cm" and p.labels["speed"] == 50 for p in pts)


def test_baseline_modes_run_on_the_sensors_only(tmp_path):
    from fmus.errors import ModeError
    from master.scenarios.modes import mode_system

    with pytest.raises(ModeError, match="runs on the sensors only"):
        mode_system("skyhook", tmp_path, "paper")
    s = mode_system("lq-ftc", tmp_path, "realistic")
    ctrl = s.instance("controller")
    assert ctrl.fmu.name == "BaselineController.fmu"
    assert ctrl.start_values == {"law": 7, "fault_tolerant": True}
    # fed by the sensors and the estimate only, never by the plant's true state
    feeds = {c.src.split(".")[0] for c in s.connections if c.dst.startswith("controller.")}
    assert feeds == {"sensors", "estimator"}


def test_tuned_gains_are_the_defaults():
    """BaselineGains' defaults are the tuning's result (docs/baseline_tuning.json, written by
    studies/tune_baselines.py)."""
    from fmus.core.baseline_laws import BaselineGains

    doc = json.loads((ROOT / "docs" / "baseline_tuning.json").read_text())
    g = BaselineGains()
    for law in doc["laws"].values():
        for name, v in law["gains"].items():
            assert getattr(g, name) == pytest.approx(v, rel=1e-3), name


def test_points_without_a_healthy_reference_are_counted_not_dropped_silently(tmp_path):
    """A faulty point whose road has no healthy passive c0 run is left out of the tables,
    and the section says how many and why; with none left it still says so."""
    spec = load(ROOT / "sweeps" / "benchmark.toml")
    orphan = [_row(2, m, 1.0, 0.5, road="ISO C") for m in ("passive-c0", "nominal", "ftc")]
    lines = benchmark.section(_rows() + orphan, spec, tmp_path, _faulty)
    assert any(line.startswith("1 of 3 points are left out") for line in lines)
    lines = benchmark.section(orphan, spec, tmp_path, _faulty)
    assert lines[0].startswith("## Benchmark") and "1 of 1 points are left out" in lines[2]
    assert not any(line.startswith("**J") for line in lines)
