"""RoadProfile FMU, driven through fmpy: the raised-cosine bump."""

import math

import numpy as np
import pytest

from tests.fmu_driver import Driver


def _profile(fmu_dir, **params):
    ts, zr, zr_dot = [0.0], [], []
    with Driver(fmu_dir / "RoadProfile.fmu", params) as d:
        zr.append(d.get("zr")[0])
        zr_dot.append(d.get("zr_dot")[0])
        for _ in range(3000):
            d.step(1e-3)
            ts.append(d.t)
            a, b = d.get("zr", "zr_dot")
            zr.append(a)
            zr_dot.append(b)
    return np.array(ts), np.array(zr), np.array(zr_dot)


def test_default_bump_shape_start_end_peak(fmu_dir):
    t, zr, zr_dot = _profile(fmu_dir)
    on = (t >= 1.0) & (t <= 1.5)
    assert np.all(zr[t < 1.0] == 0.0) and np.all(zr[t > 1.5 + 1e-12] == 0.0)
    expected = 0.015 * (1 - np.cos(2 * math.pi * (t[on] - 1.0) / 0.5))
    np.testing.assert_allclose(zr[on], expected, atol=1e-15)
    assert zr.max() == pytest.approx(0.03, abs=1e-15)
    assert t[np.argmax(zr)] == pytest.approx(1.25, abs=1e-9)
    np.testing.assert_allclose(np.gradient(zr, t)[on][5:-5], zr_dot[on][5:-5], atol=2e-4)


def test_parameters_move_the_bump(fmu_dir):
    t, zr, _ = _profile(fmu_dir, bump_height=0.05, bump_start=0.5, bump_duration=1.0)
    assert zr.max() == pytest.approx(0.05)
    assert t[np.argmax(zr)] == pytest.approx(1.0, abs=1e-9)
    assert np.all(zr[t < 0.5] == 0.0) and np.all(zr[t > 1.5 + 1e-12] == 0.0)


def test_invalid_duration_is_a_clear_non_fatal_error(fmu_dir):
    from fmpy.fmi1 import FMICallException

    with Driver(fmu_dir / "RoadProfile.fmu", {"bump_duration": -1.0}) as d:
        with pytest.raises(FMICallException) as e:
            d.step(1e-3)
        assert e.value.status == 2  # fmi2Discard, never fmi2Fatal
        messages = " ".join(m for _, _, m in d.log)
        assert "bump_duration = -1.0" in messages and "> 0 s" in messages
