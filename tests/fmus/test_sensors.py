"""Sensors FMU through fmpy: noise statistics, scaling with the step, bias, quantisation,
determinism per seed, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.core.sensors import DEFAULT_SIGMA
from tests.fmu_driver import Driver

TRUE = {"zdef": 0.012, "zs_ddot": 1.5, "zus_ddot": -3.0}
OUT = ("zdef_m", "zs_ddot_m", "zus_ddot_m")


def _samples(fmu_dir, n: int, h: float = 1e-3, **params) -> np.ndarray:
    with Driver(fmu_dir / "Sensors.fmu", params) as d:
        d.set(**TRUE)
        rows = np.empty((n, 3))
        for k in range(n):
            d.step(h)
            rows[k] = d.get(*OUT)
    return rows


def test_noise_is_white_unbiased_and_has_the_set_standard_deviation(fmu_dir):
    y = _samples(fmu_dir, 100_000)
    for j, ch in enumerate(TRUE):
        e = y[:, j] - TRUE[ch]
        sigma = DEFAULT_SIGMA[ch]
        assert abs(np.std(e) / sigma - 1.0) < 0.05, ch
        assert abs(np.mean(e)) < 5 * sigma / np.sqrt(len(e)), ch
        lag1 = np.corrcoef(e[:-1], e[1:])[0, 1]
        assert abs(lag1) < 0.02, ch  # a new sample every step
    # the three channels are independent
    assert abs(np.corrcoef((y - list(TRUE.values())).T)[0, 1]) < 0.02


def test_noise_density_is_constant_across_steps(fmu_dir):
    """sigma is per sample at 1 ms: a 4 ms step has sigma / 2, a 0.25 ms one 2 sigma."""
    for h, factor in ((4e-3, 0.5), (2.5e-4, 2.0)):
        y = _samples(fmu_dir, 20_000, h)
        for j, ch in enumerate(TRUE):
            ratio = np.std(y[:, j] - TRUE[ch]) / (DEFAULT_SIGMA[ch] * factor)
            assert abs(ratio - 1.0) < 0.05, (h, ch)


def test_same_seed_same_noise_other_seed_other_noise(fmu_dir):
    a = _samples(fmu_dir, 200, seed=7)
    b = _samples(fmu_dir, 200, seed=7)
    c = _samples(fmu_dir, 200, seed=8)
    assert np.array_equal(a, b)
    assert not np.any(a == c)


def test_bias_and_quantisation(fmu_dir):
    y = _samples(fmu_dir, 2000, bias_zs_ddot=0.3, q_zdef=1e-3, sigma_zus_ddot=0.0,
                 bias_zus_ddot=-0.25, q_zus_ddot=0.1)
    assert np.mean(y[:, 1]) == pytest.approx(TRUE["zs_ddot"] + 0.3, abs=5e-3)
    steps = y[:, 0] / 1e-3
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert set(np.round(y[:, 0], 9)) <= {0.011, 0.012, 0.013}
    # noise-free wheel channel: -3.0 - 0.25 = -3.25, quantised to 0.1 -> -3.2 (half up)
    np.testing.assert_allclose(y[:, 2], -3.2, atol=1e-12)


def test_zero_noise_is_the_true_signal(fmu_dir):
    y = _samples(fmu_dir, 10, sigma_zdef=0.0, sigma_zs_ddot=0.0, sigma_zus_ddot=0.0)
    np.testing.assert_array_equal(y, np.tile(list(TRUE.values()), (10, 1)))


@pytest.mark.parametrize("params, text", [
    ({"sigma_zdef": -1e-4}, "sigma_zdef = -0.0001 is not allowed: must be finite and >= 0 m"),
    ({"q_zs_ddot": float("nan")}, "q_zs_ddot = nan is not allowed"),
])
def test_invalid_parameters_are_a_clear_non_fatal_error(fmu_dir, params, text):
    with Driver(fmu_dir / "Sensors.fmu", params) as d:
        assert text in " ".join(m for _, m in d.refused_step(1e-3))
