"""The declared sensors: the height-noise check, the gate on declared noise, SensorSpec.

fmus/core/noise_check.py, fmus/core/damper_efficiency.py (gate), fmus/core/sensors.py; the
realistic rows through the in-process loop (synthesis/closed_loop.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from fmus.core.model import TABLE1
from fmus.core.noise_check import HeightNoiseCheck
from fmus.core.quarter_car import QuarterCar
from fmus.core.road import Iso8608Road
from fmus.core.sensors import Sensors, SensorSpec
from synthesis.artifact import load
from synthesis.closed_loop import simulate, step_and_measure

H = 1e-3


def _ratios(road, factor: float, T: float = 6.0, seed: int = 7) -> np.ndarray:
    """noise_ratio over a passive c0 run: the parts ``factor`` times noisier than declared."""
    spec, plant = SensorSpec(), QuarterCar(TABLE1)
    sens = Sensors(tuple(factor * s for s in (spec.sigma_zdef, spec.sigma_zs_ddot,
                                              spec.sigma_zus_ddot)), (0.0,) * 3, (0.0,) * 3,
                   seed)
    check, out = HeightNoiseCheck(spec, 1.0), []
    for k in range(int(T / H)):
        zr, zr_dot = road(k * H)
        x = plant.x
        y = step_and_measure(plant, sens, H, zr, zr_dot, TABLE1.c0 * (x[1] - x[3]), 1.0)
        check.step(H, y[0], y[1] - y[2])
        out.append(check.ratio)
    return np.array(out)


@pytest.mark.parametrize("road", [lambda t: (0.0, 0.0), Iso8608Road("D", 90.0, 3)],
                         ids=["flat", "ISO D 90"])
def test_the_check_measures_the_height_noise_on_any_road(road):
    """1 for a sensor as declared, 4 for one twice as noisy, whatever the road."""
    ok, twice = _ratios(road, 1.0)[2000:], _ratios(road, 2.0)[2000:]
    assert 0.8 <= ok.min() and ok.max() <= 1.25, (ok.min(), ok.max())
    assert 3.0 <= twice.min() and twice.max() <= 5.2, (twice.min(), twice.max())


def test_check_and_spec_refuse_bad_values():
    with pytest.raises(ValueError, match="T_noise"):
        HeightNoiseCheck(SensorSpec(), 0.0)
    with pytest.raises(ValueError, match="sigma_zdef = -0.001"):
        SensorSpec(sigma_zdef=-1e-3)
    with pytest.raises(ValueError, match="q_zs_ddot"):
        SensorSpec(q_zs_ddot=float("nan"))


@pytest.fixture(scope="module")
def artifact():
    return load()


def _rest(artifact, sensors: dict, alpha: float = 1.0) -> dict:
    return simulate(artifact, mode="ftc", t_end=5.0, config="realistic",
                    road={"profile": 1, "bump_height": 0.0}, fault={"alpha0": alpha},
                    sensors={"seed": 11, **sensors})


@pytest.mark.parametrize("sigma", [1e-4, 3e-4, 1e-3])
def test_a_car_at_rest_keeps_its_prior_whatever_the_declared_height_noise(artifact, sigma):
    """The fixed 0.3 mm gate opened on height noise alone and learnt alpha from it (a
    healthy car at rest with a 0.3 mm sensor fell to 0.05 within 0.5 s); the gate on the
    declared noise never opens at rest."""
    r = _rest(artifact, {"sigma_zdef": sigma})
    assert np.all(r["alpha_hat"] == 1.0) and not np.any(r["learning"])
    assert np.all(r["sensors_match"][100:] == 1.0)


def test_undeclared_noise_is_reported_and_not_learnt_from(artifact):
    r = _rest(artifact, {"noise_factor": 3.0}, alpha=0.5)
    assert np.all(r["sensors_match"][500:] == 0.0)
    assert 6.0 <= r["noise_ratio"][-1] <= 12.0  # 9 expected
    assert np.all(r["alpha_hat"] == 1.0)
