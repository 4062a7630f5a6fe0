"""LpvFtcController FMU, driven through fmpy: sampling, both configurations, modes, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fmus.build import ARTIFACT
from fmus.core.controller_ecu import ControllerEcu
from fmus.core.design import Design
from fmus.core.lpv_controller import DEFAULT_MU, LpvController
from fmus.core.model import TABLE1
from fmus.core.suspension_observer import SuspensionObserver
from synthesis.artifact import load
from tests.fmu_driver import Driver

LAW = ("F_req", "u", "rho", "eps")
STATE = ("zs", "zs_dot", "zus", "zus_dot", "zr")
SENSORS = ("zdef_m", "zs_ddot_m", "zus_ddot_m")
X_HAT = ("zdef_hat", "zs_dot_hat", "zt_hat", "zus_dot_hat")


def _ctrl(fmu_dir, **params):
    return Driver(fmu_dir / "LpvFtcController.fmu", params)


def _design() -> Design:
    return load(ARTIFACT)


def _law(ftc: bool) -> LpvController:
    c = _design().controller
    return LpvController(c, TABLE1, mu=DEFAULT_MU, rho_min=c.rho_min,
                         rho_max=c.rho_max, fault_tolerant=ftc)


def _samples(n: int, seed: int = 5) -> np.ndarray:
    """Plausible true signals: zs, zs_dot, zus, zus_dot, zr."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 5)) * [0.01, 0.2, 0.005, 0.3, 0.003]


def test_no_output_has_direct_feed_through(fmu_dir):
    """The request is computed in doStep and held (an ECU's sample): no algebraic loop
    through the plant's accelerations, which depend directly on F_req."""
    md = read_model_description(str(fmu_dir / "LpvFtcController.fmu"))
    for out in md.outputs:
        assert not out.dependencies, (out.variable.name, out.dependencies)
    with _ctrl(fmu_dir, fault_tolerant=True) as d:
        d.set(zs_dot=0.3, zus_dot=-0.1, zr=0.01, alpha_hat=0.5)
        rho0 = _design().controller.rho_min
        assert d.get(*LAW) == [0.0, 0.0, rho0, 0.0]  # nothing sampled yet
        d.step(1e-3)
        first = d.get(*LAW)
        assert first[0] != 0.0
        d.set(zs_dot=-0.3, zus_dot=0.2)  # new inputs change nothing until the next sample
        assert d.get(*LAW) == first


@pytest.mark.parametrize("ftc", [False, True])
@pytest.mark.parametrize("alpha_hat", [1.0, 0.6])
def test_paper_configuration_is_the_core_sampled(fmu_dir, ftc, alpha_hat):
    """measurements = 1: the true state and road go to the core at every doStep (x = [zs -
    zus, zs_dot, zus - zr, zus_dot]); the outputs are the core's, bit for bit."""
    ecu = ControllerEcu(_law(ftc), TABLE1, "state")
    with _ctrl(fmu_dir, fault_tolerant=ftc) as d:
        for s in _samples(200):
            d.set(**dict(zip(STATE, s)), alpha_hat=alpha_hat)
            d.step(1e-3)
            ecu.sample_state(1e-3, *s, alpha_hat)
            assert d.get(*LAW) == list(ecu.law.outputs())
            assert d.get(*X_HAT) == list(ecu.x_hat)
            assert d.get("kappa")[0] == ecu.law.kappa


def test_realistic_configuration_uses_its_observer_only(fmu_dir):
    """measurements = 2: the law runs on the observer's estimate from the three sensor
    samples; the state inputs are ignored."""
    ecu = ControllerEcu(_law(True), TABLE1, "sensors", SuspensionObserver(TABLE1))
    rng = np.random.default_rng(3)
    with _ctrl(fmu_dir, fault_tolerant=True, measurements=2) as d:
        for k in range(300):
            y = rng.normal(size=3) * [0.005, 1.0, 5.0]
            d.set(**dict(zip(SENSORS, y)), zs=1.0 if k % 2 else -1.0, zs_dot=5.0,
                  alpha_hat=0.7)
            d.step(1e-3)
            ecu.sample_sensors(1e-3, *y, 0.7)
            assert d.get(*LAW, *X_HAT) == list(ecu.law.outputs()) + list(ecu.x_hat)


@pytest.mark.parametrize("ftc_law", [1, 2])
def test_modes_differ_only_where_they_should(fmu_dir, ftc_law):
    """With alpha_hat = 1 nominal and FTC are identical; with alpha_hat < 1 nominal ignores
    it and FTC requests more force from the leaking damper (law 1 once its stationarity
    feature has seen a continuous excitation: a 2 Hz deflection for 4 s)."""
    t = np.arange(4000) * 1e-3
    base = np.zeros((len(t), 5))
    base[:, 0] = 0.01 * np.sin(2 * np.pi * 2.0 * t)
    base[:, 1] = 0.01 * 2 * np.pi * 2.0 * np.cos(2 * np.pi * 2.0 * t)
    samples = base + 0.1 * _samples(len(t))
    runs = {}
    for ftc in (False, True):
        for ah in (1.0, 0.6):
            rows = []
            with _ctrl(fmu_dir, fault_tolerant=ftc, ftc_law=ftc_law) as d:
                for s in samples:
                    d.set(**dict(zip(STATE, s)), alpha_hat=ah)
                    d.step(1e-3)
                    rows.append(d.get(*LAW, "kappa"))
            runs[ftc, ah] = np.array(rows)
    np.testing.assert_array_equal(runs[False, 1.0][:, :4], runs[True, 1.0][:, :4])
    np.testing.assert_array_equal(runs[False, 0.6], runs[False, 1.0])  # nominal ignores it
    ftc, nom = runs[True, 0.6], runs[False, 0.6]
    late = slice(3000, None)
    assert np.mean(ftc[late, 4]) > 0.9 and np.all(nom[:, 4] == 0.0)
    assert np.mean(np.abs(ftc[late, 0])) > 1.1 * np.mean(np.abs(nom[late, 0]))


@pytest.mark.parametrize("params, expected", [
    ({"measurements": 3}, "measurements = 3 is not allowed"),
    ({"measurements": 2, "sigma_zdef": 0.0}, "sigma_zdef = 0.0 is not allowed"),
    ({"measurements": 2, "q_road": -1.0}, "q_road = -1.0 is not allowed"),
    ({"alpha_floor": 0.0}, "alpha_floor = 0.0 is not allowed"),
])
def test_bad_parameters_are_logged_and_discarded(fmu_dir, params, expected):
    with _ctrl(fmu_dir, **params) as d:
        logged = d.refused_step(1e-3)
        assert any(expected in m for status, m in logged if status == 3), logged


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.floats(-0.2, 0.2), st.floats(-2, 2), st.floats(-0.1, 0.1),
                          st.floats(-5, 5), st.floats(-0.1, 0.1), st.floats(-50, 50),
                          st.floats(0.0, 1.0)), min_size=5, max_size=30),
       st.booleans(), st.sampled_from([1, 2]))
def test_request_always_finite_and_in_range(fmu_dir, samples, ftc, measurements):
    with _ctrl(fmu_dir, fault_tolerant=ftc, measurements=measurements) as d:
        for zs, vs, zus, vus, zr, acc, ah in samples:
            d.set(zs=zs, zs_dot=vs, zus=zus, zus_dot=vus, zr=zr, zdef_m=zs - zus,
                  zs_ddot_m=acc, zus_ddot_m=-acc, alpha_hat=ah)
            d.step(1e-3)
            F, u, rho, eps, kappa = d.get(*LAW, "kappa")
            assert all(math.isfinite(v) for v in (F, u, rho, eps, kappa))
            assert 0.15 <= rho <= 1.0 and eps >= 0.0 and 0.0 <= kappa <= 1.0
