"""Property: on random rows of the realistic configuration (road seed, class and speed,
declared sensor noise, fault, load), a healthy car is never taken for a dead damper and the
fault-tolerant law does no harm.

The rows come from a seeded generator (``ROW_SEED``; ``SFTC_PROPERTY_SEED`` in the
environment draws another set), from ranges that hold none of the seeds the estimator and
the law were tuned on (road seeds 1-20) nor the envelope's (101-120). Each row runs the
in-process reference loop (synthesis/closed_loop.py, which the FMUs reproduce to 1e-9,
tests/master/test_realistic_configuration.py) for ``T_END``:

* healthy: alpha_hat >= 0.9 for >= 99 % of the run, start-up included, and never below
  0.7 (README "Results: the fault estimator on the envelope");
* faulty (constant alpha): J of LPV-FTC <= ``HARM`` J of LPV nominal on the same car and
  road, J against the healthy passive c0 car (README "Performance index J").
"""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

from fmus.core.model import TABLE1
from fmus.core.sensors import DEFAULT_SIGMA
from fmus.metrics import performance_index
from synthesis.artifact import load
from synthesis.closed_loop import metrics, simulate

T_END = 8.0
ROWS = 12
ROW_SEED = 20261222
HARM = 1.005


def draw_rows(seed: int, n: int) -> list[dict]:
    """``n`` rows from the generator seeded with ``seed``: half healthy, half faulty."""
    rng = np.random.default_rng(seed)
    return [{"seed": int(rng.integers(1000, 2**31 - 1)),
             "road_class": int(rng.integers(1, 5)),  # A..D
             "speed": float(rng.uniform(20.0, 110.0)),
             "noise": float(rng.choice([1.0, 2.0, 5.0])),  # declared
             "alpha": 1.0 if i % 2 == 0 else float(rng.uniform(0.3, 0.9)),
             "load": float(rng.uniform(0.8, 1.25))} for i in range(n)]


ALL_ROWS = draw_rows(int(os.environ.get("SFTC_PROPERTY_SEED", ROW_SEED)), ROWS)


@pytest.fixture(scope="module")
def artifact():
    return load()


def _run(artifact, row: dict, mode: str, alpha: float) -> dict:
    sensors = {"seed": row["seed"]} | {f"sigma_{c}": s * row["noise"]
                                       for c, s in DEFAULT_SIGMA.items()}
    return simulate(artifact, mode=mode, t_end=T_END, config="realistic",
                    road={"profile": 2, "road_class": row["road_class"], "seed": row["seed"],
                          "speed": row["speed"]},
                    fault={"alpha0": alpha}, sensors=sensors,
                    plant_p=replace(TABLE1, ms=TABLE1.ms * row["load"]),
                    passive_c=TABLE1.c0 if mode == "passive" else None)


@pytest.mark.slow
@pytest.mark.parametrize("row", ALL_ROWS, ids=lambda r: (
    f"{'ABCD'[r['road_class'] - 1]}-{r['speed']:.0f}kmh-a{r['alpha']:.2f}-n{r['noise']:g}"))
def test_no_dead_damper_on_a_healthy_car_and_no_harm(artifact, row):
    if row["alpha"] == 1.0:
        ah = _run(artifact, row, "ftc", 1.0)["alpha_hat"]
        assert np.mean(ah >= 0.9) >= 0.99 and np.min(ah) >= 0.7, (
            f"healthy car read as faulty: alpha_hat >= 0.9 for {100 * np.mean(ah >= 0.9):.2f} "
            f"% of the run, min {np.min(ah):.3f}")
        return
    ref = metrics(_run(artifact, row, "passive", 1.0))
    j = {m: performance_index(metrics(_run(artifact, row, m, row["alpha"])), ref)["J"]
         for m in ("ftc", "nominal")}
    assert j["ftc"] <= HARM * j["nominal"], (
        f"harm: J {j['ftc']:.4f} with FTC, {j['nominal']:.4f} nominal")


def test_rows_are_drawn_not_picked():
    """The generator gives the rows (another seed, other rows) and avoids the tuned seeds."""
    a, b = draw_rows(ROW_SEED, ROWS), draw_rows(ROW_SEED + 1, ROWS)
    assert a == draw_rows(ROW_SEED, ROWS) and a != b
    assert all(r["seed"] >= 1000 for r in a + b)
