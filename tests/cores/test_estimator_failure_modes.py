"""The fault estimator against its known failure modes, each on one short
representative row of the envelope (realistic configuration: Sensors with default noise,
estimator in sensors mode, LPV-FTC on the estimates), asserting the acceptance figure.

In-process (synthesis/closed_loop.py, the same cores as the FMUs and bit-identical to their
co-simulation, tests/master/test_realistic_configuration.py); the whole envelope is
studies/estimator_envelope.py."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fmus.core.design import Design
from fmus.core.model import TABLE1
from fmus.metrics import settle_time
from synthesis.artifact import load
from synthesis.closed_loop import simulate

ISO_C_60 = {"profile": 2, "road_class": 3, "seed": 1, "speed": 60}
PAPER_BUMP = {"profile": 1}  # RoadProfile defaults: 3 cm, 4.17 m, 30 km/h, from 1 s


@pytest.fixture(scope="module")
def artifact() -> Design:
    return load()


def _run(artifact, road, fault, t_end, **kw) -> dict:
    return simulate(artifact, mode="ftc", config="realistic", road=road, fault=fault,
                    t_end=t_end, **kw)


def test_noise_the_fault_is_seen_on_the_papers_bump(artifact):
    """Sensor noise hid the fault (alpha_hat 0.68-1.0 for 0.5 with noise far below a real
    sensor's). With the default sensors: settled within 0.05 of 0.5 by 1.6 s."""
    r = _run(artifact, PAPER_BUMP, {"alpha0": 0.5}, 4.0)
    st = settle_time(r["t"], r["alpha_hat"], 0.5)
    assert st is not None and st <= 1.6, st


def test_paper_configuration_keeps_its_bump_figure(artifact):
    r = simulate(artifact, alpha=0.5, mode="ftc")
    st = settle_time(r["t"], r["alpha_hat"], 0.5)
    assert st is not None and st <= 2.5, st


def test_random_road_constant_fault_is_tracked(artifact):
    """ISO 8608 roads made alpha_hat wrong by 0.10-0.28. ISO C, 60 km/h, alpha 0.5: mean
    |alpha_hat - alpha| <= 0.03 over the second half of a 12 s run."""
    r = _run(artifact, ISO_C_60, {"alpha0": 0.5}, 12.0)
    m = r["t"] >= 6.0
    assert np.mean(np.abs(r["alpha_hat"][m] - 0.5)) <= 0.03


def test_healthy_car_no_false_fault_on_a_random_road(artifact):
    """A healthy car on ISO roads averaged 0.70-0.79 with dips to 0. ISO C, 60 km/h: mean
    alpha_hat >= 0.96 and its 5th percentile >= 0.90 (5-10 s)."""
    r = _run(artifact, ISO_C_60, {"alpha0": 1.0}, 10.0)
    a = r["alpha_hat"][r["t"] >= 5.0]
    assert np.mean(a) >= 0.96 and np.percentile(a, 5) >= 0.90


def test_slow_bump_the_fault_is_learned(artifact):
    """A 1 cm bump at 10 km/h left alpha_hat at 0.68 for 0.5: it settles within 0.05."""
    road = {"profile": 1, "bump_height": 0.01, "speed": 10.0}
    r = _run(artifact, road, {"alpha0": 0.5}, 6.0)
    st = settle_time(r["t"], r["alpha_hat"], 0.5)
    assert st is not None, r["alpha_hat"][-1]


def test_step_fault_is_tracked_within_a_second(artifact):
    """alpha 1 -> 0.5 at 4 s on ISO C, 60 km/h: within 0.05 of 0.5 from t0 + 1 s on."""
    r = _run(artifact, ISO_C_60, {"shape": 2, "alpha0": 1.0, "alpha1": 0.5, "t0": 4.0}, 8.0)
    m = r["t"] >= 4.0
    st = settle_time(r["t"][m], r["alpha_hat"][m], 0.5)
    assert st is not None and st <= 5.0, st


@pytest.mark.parametrize("factor", [0.8, 1.2])
def test_loaded_car_the_mass_is_learned_and_alpha_unbiased(artifact, factor):
    """Sprung mass +-20 % in the plant, the estimator keeps its nominal parameters: it
    learns ms, and alpha_hat stays within the figure (0.03 + 0.05)."""
    p = replace(TABLE1, ms=TABLE1.ms * factor)
    r = _run(artifact, ISO_C_60, {"alpha0": 0.5}, 12.0, plant_p=p)
    m = r["t"] >= 6.0
    assert np.mean(np.abs(r["alpha_hat"][m] - 0.5)) <= 0.03 + 0.05
    assert abs(r["ms_hat"][-1] / p.ms - 1.0) < 0.03


def test_same_behaviour_at_half_one_and_two_milliseconds(artifact):
    """Everything sampled in continuous time: the same figures at 0.5, 1 and 2 ms."""
    means = []
    for h in (5e-4, 1e-3, 2e-3):
        r = _run(artifact, ISO_C_60, {"alpha0": 0.5}, 10.0, h=h)
        a = r["alpha_hat"][r["t"] >= 5.0]
        assert np.mean(np.abs(a - 0.5)) <= 0.03, h
        means.append(np.mean(a))
        st = settle_time(*(lambda q: (q["t"], q["alpha_hat"]))(
            _run(artifact, PAPER_BUMP, {"alpha0": 0.5}, 3.0, h=h)), 0.5)
        assert st is not None and st <= 1.6, (h, st)
    assert max(means) - min(means) < 0.01, means
