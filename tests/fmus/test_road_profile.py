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
    # 8.33 m at 30 km/h: 1 s on the bump
    t, zr, _ = _profile(fmu_dir, bump_height=0.05, bump_start=0.5, bump_length=30 / 3.6)
    assert zr.max() == pytest.approx(0.05)
    assert t[np.argmax(zr)] == pytest.approx(1.0, abs=1e-9)
    assert np.all(zr[t < 0.5] == 0.0) and np.all(zr[t > 1.5 + 1e-12] == 0.0)


@pytest.mark.parametrize("speed, duration", [(15.0, 1.0), (60.0, 0.25), (90.0, 1 / 6)])
def test_speed_sets_the_time_on_the_bump(fmu_dir, speed, duration):
    """The default 4.17 m bump: 0.5 s at 30 km/h, so duration = 0.5 * 30 / speed."""
    t, zr, _ = _profile(fmu_dir, speed=speed)
    inside = t[zr > 0.0]
    assert inside[0] == pytest.approx(1.0, abs=1.01e-3)
    assert inside[-1] == pytest.approx(1.0 + duration, abs=1.01e-3)
    assert t[np.argmax(zr)] == pytest.approx(1.0 + duration / 2, abs=0.51e-3)


def test_invalid_length_is_a_clear_non_fatal_error(fmu_dir):
    with Driver(fmu_dir / "RoadProfile.fmu", {"bump_length": -1.0}) as d:
        messages = " ".join(m for _, m in d.refused_step(1e-3))
        assert "bump_length = -1.0" in messages and "> 0 m" in messages
