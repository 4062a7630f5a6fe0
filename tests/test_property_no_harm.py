"""Property: on random rows of the realistic configuration (road seed, class and speed,
declared sensor noise, fault, load), a healthy car is never taken for a dead damper and the
fault-tolerant law does no harm.

Each row is drawn by hypothesis (derandomized: the same rows on every run, shrunk to the
simplest failing one on a failure) from ranges disjoint from the seeds the estimator and
the law were tuned on; it runs the in-process reference loop (synthesis/closed_loop.py,
which the FMUs reproduce to 1e-9, tests/test_realistic_configuration.py) for 10 s:

* healthy: alpha_hat >= 0.9 for >= 99 % of the run, start-up included, and never below
  0.7 (README "Results: the fault estimator on the envelope");
* faulty (constant alpha): J of LPV-FTC <= 1.005 J of LPV nominal on the same car and road,
  J against the healthy passive c0 car (README "Performance index J").
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fmus.core.model import TABLE1
from fmus.core.sensors import DEFAULT_SIGMA
from fmus.metrics import performance_index
from synthesis.artifact import load
from synthesis.closed_loop import metrics, simulate

T_END = 10.0
ROWS = st.fixed_dictionaries({
    "seed": st.integers(min_value=10_000, max_value=2**31 - 1),
    "road_class": st.integers(min_value=1, max_value=4),  # A..D
    "speed": st.sampled_from([30.0, 50.0, 70.0, 90.0, 110.0]),
    "noise": st.sampled_from([1.0, 2.0, 5.0]),  # declared
    "alpha": st.sampled_from([1.0, 0.7, 0.5, 0.3]),
    "load": st.sampled_from([0.8, 1.0, 1.25]),
})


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


@settings(max_examples=10, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(row=ROWS)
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
    assert j["ftc"] <= 1.005 * j["nominal"], (
        f"harm: J {j['ftc']:.4f} with FTC, {j['nominal']:.4f} nominal")
