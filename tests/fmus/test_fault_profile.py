"""FaultProfile FMU through fmpy: the four shapes of alpha(t) and clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from tests.fmu_driver import Driver


def _alpha(fmu_dir, t_end: float = 3.0, h: float = 1e-3, **params):
    ts, a = [0.0], []
    with Driver(fmu_dir / "FaultProfile.fmu", params) as d:
        a.append(d.get("alpha")[0])
        for _ in range(round(t_end / h)):
            d.step(h)
            ts.append(d.t)
            a.append(d.get("alpha")[0])
    return np.array(ts), np.array(a)


def test_default_is_healthy(fmu_dir):
    _, a = _alpha(fmu_dir)
    assert np.all(a == 1.0)


def test_constant_step_ramp_square(fmu_dir):
    t, a = _alpha(fmu_dir, shape=1, alpha0=0.5)
    assert np.all(a == 0.5)
    t, a = _alpha(fmu_dir, shape=2, alpha0=1.0, alpha1=0.5, t0=1.0)
    assert np.all(a[t < 1.0 - 1e-9] == 1.0) and np.all(a[t > 1.0 - 1e-9] == 0.5)
    t, a = _alpha(fmu_dir, shape=3, alpha0=1.0, alpha1=0.3, t0=1.0, t1=2.0)
    mid = (t > 1.0) & (t < 2.0)
    np.testing.assert_allclose(a[mid], 1.0 - 0.7 * (t[mid] - 1.0), atol=1e-12)
    assert np.all(a[t <= 1.0] == 1.0) and np.all(a[t >= 2.0] == pytest.approx(0.3))
    t, a = _alpha(fmu_dir, shape=4, alpha0=1.0, alpha1=0.3, t0=0.5, period=1.0)
    assert np.all(a[t < 0.5 - 1e-9] == 1.0)
    phase = (t - 0.5) % 1.0
    on = (t >= 0.5 + 1e-9) & (np.abs(phase - 0.5) > 1e-6) & (phase > 1e-6)
    np.testing.assert_array_equal(a[on], np.where(phase[on] < 0.5, 1.0, 0.3))


@pytest.mark.parametrize("params, text", [
    ({"alpha1": 1.5}, "alpha1 = 1.5 is not allowed: must be in [0, 1]"),
    ({"shape": 3, "t0": 2.0, "t1": 1.0}, "the ramp must end after t0 = 2.0 s"),
    ({"shape": 9}, "shape = 9 is not allowed"),
])
def test_invalid_parameters_are_a_clear_non_fatal_error(fmu_dir, params, text):
    with Driver(fmu_dir / "FaultProfile.fmu", params) as d:
        assert text in " ".join(m for _, m in d.refused_step(1e-3))
