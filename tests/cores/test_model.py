"""The model module: eq. (4) matrices against the physical equations, domain D."""

import numpy as np
import pytest

from fmus.core import model
from fmus.core.quarter_car import QuarterCar


def test_table1_values():
    p = model.TABLE1
    assert (p.ms, p.mus, p.ks, p.kt, p.c_min, p.c_max) == (315, 37.5, 29500, 210000, 700, 5000)
    assert p.c0 == 2850.0


def test_state_space_matches_plant_core_derivative():
    """x' of eq. (4) with u = f = 0 equals the core's eq. (1) with the c0 damper."""
    ss = model.state_space()
    car = QuarterCar()
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = rng.normal(size=4) * [0.02, 0.2, 0.01, 0.3]
        zr = rng.normal() * 0.01
        v = x[1] - x[3]
        F = model.TABLE1.c0 * v  # inside D: delivered exactly
        dx_core = np.array(car.derivative(tuple(x), zr, F, 1.0))
        dx_ss = ss.A @ x + ss.B1[:, 0] * zr
        np.testing.assert_allclose(dx_core, dx_ss, rtol=1e-12, atol=1e-12)
        # u enters through B2 exactly like the damper force beyond c0 zdef_dot
        u = 0.3 * model.TABLE1.c_max * v - model.TABLE1.c0 * v
        dx_core = np.array(car.derivative(tuple(x), zr, model.TABLE1.c0 * v + u, 1.0))
        np.testing.assert_allclose(dx_core, dx_ss + ss.B2[:, 0] * u, rtol=1e-9, atol=1e-9)


def test_projection_onto_domain():
    p = model.TABLE1
    assert model.project(1e5, 0.1) == pytest.approx(p.c_max * 0.1)
    assert model.project(-1e5, 0.1) == pytest.approx(p.c_min * 0.1)
    assert model.project(1e5, -0.1) == pytest.approx(-p.c_min * 0.1)
    assert model.project(-1e5, -0.1) == pytest.approx(-p.c_max * 0.1)
    assert model.project(300.0, 0.1) == 300.0
    assert model.project(123.0, 0.0) == 0.0
    assert model.delivered_force(1e5, 0.1, 0.5) == pytest.approx(0.5 * p.c_max * 0.1)


def test_invalid_parameters_named():
    bad = model.QuarterCarParameters(ms=-1.0, c_min=6000.0)
    msgs = " ".join(bad.problems())
    assert "ms = -1.0" in msgs and "c_max" in msgs
    with pytest.raises(ValueError, match="ms = -1.0"):
        QuarterCar(bad)
