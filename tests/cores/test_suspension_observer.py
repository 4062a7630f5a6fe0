"""The controller's observer: road-relative states and accelerometer biases from the three
sensors only."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from fmus.core.model import TABLE1
from fmus.core.quarter_car import QuarterCar
from fmus.core.road import Iso8608Road, bump
from fmus.core.sensors import Sensors, SensorSpec
from fmus.core.suspension_observer import (
    N,
    SuspensionObserver,
    model_matrices,
    noise,
    output_row,
)

SIGMA = (1e-4, 0.05, 0.5)


def _run(road, T, h=1e-3, bias=(0.0, 0.0, 0.0), alpha=0.5, seed=3, **kw):
    """A passive c0 car with a leaking damper; returns (true x, estimated x, estimated
    biases) per sample."""
    car = QuarterCar(TABLE1)
    sens = Sensors(SIGMA, bias, (0.0, 0.0, 0.0), seed)
    obs = SuspensionObserver(TABLE1, **kw)
    true, est, b = [], [], []
    for k in range(int(round(T / h))):
        t = k * h
        zr, zrd = road(t)
        F = TABLE1.c0 * (car.x[1] - car.x[3])
        car.step(h, zr, zrd, F, alpha)
        x = car.x
        zr1 = zr + zrd * h
        acc = car.accelerations(zr1, F, alpha)
        sens.step(h)
        est.append(obs.update(h, *sens.measure((x[0] - x[2], acc[0], acc[1]))))
        b.append(obs.bias)
        true.append((x[0] - x[2], x[1], x[2] - zr1, x[3]))
    return np.array(true), np.array(est), np.array(b)


def _rel_err(true, est, first=0):
    true, est = true[first:], est[first:]
    return np.sqrt(np.mean((est - true) ** 2, axis=0)) / np.sqrt(np.mean(true ** 2, axis=0))


def test_tyre_deflection_from_the_force_balance():
    """ms zs_ddot + mus zus_ddot = -kt zt for any damper force: exact, whatever alpha."""
    car, obs = QuarterCar(TABLE1, x0=(0.01, 0.2, -0.004, -0.5)), SuspensionObserver(TABLE1)
    for F, alpha, zr in ((0.0, 1.0, 0.0), (800.0, 0.3, 0.002), (-2000.0, 0.7, -0.01)):
        a = car.accelerations(zr, F, alpha)
        assert obs.tyre_deflection(*a) == pytest.approx(car.x[2] - zr, rel=1e-12)


def test_estimates_track_the_true_state_with_sensor_noise():
    """Paper bump (from start-up, biases not yet known) and an ISO C road (from 5 s), default
    noise, a 50 % leak the observer knows nothing about (RMS error / RMS value, measured:
    zdef 0.5 % / 1.0 %, zs_dot 12.5 % / 11.4 %, zt 10 % / 3.2 %, zus_dot 20 % / 7.6 %)."""
    for road, T, first in ((lambda t: bump(t, 0.03, 1.0, 0.5), 4.0, 0),
                           (Iso8608Road("C", 60.0, 1), 20.0, 5000)):
        true, est, _ = _run(road, T)
        e = _rel_err(true, est, first)
        assert e[0] < 0.02 and e[1] < 0.16, e
        assert e[2] < 0.12 and e[3] < 0.25, e


def test_same_behaviour_at_half_one_and_two_ms():
    """Noise of constant density and a consistent discretisation: the error barely depends
    on the step."""
    road = Iso8608Road("C", 60.0, 2)
    errs = [_rel_err(*_run(road, 4.0, h=h)[:2])[:2] for h in (5e-4, 1e-3, 2e-3)]
    for e in errs:
        np.testing.assert_allclose(e, errs[1], rtol=0.5, atol=0.01)


@pytest.mark.parametrize("bias", [(0.0, 0.05, 0.0), (0.0, 0.0, 0.05), (0.0, 0.2, -0.2)])
def test_accelerometer_biases_are_estimated_not_integrated(bias):
    """A constant bias on either accelerometer, at rest and on an ISO C road: estimated
    within 0.02 m/s2 after 10 s (seen: 0.003 body, 0.015 wheel), and the velocities are
    not offset by it (a leaky integrator alone would carry bias / leak, 0.08 m/s for
    0.05 m/s2): the error over the last 10 s is that of the unbiased sensors within 10 %."""
    for road in ((lambda t: (0.0, 0.0)), Iso8608Road("C", 60.0, 1)):
        true, est, b = _run(road, 20.0, bias=bias)
        ref_true, ref_est, _ = _run(road, 20.0)
        np.testing.assert_allclose(b[-10000:], np.broadcast_to(bias[1:], (10000, 2)),
                                   atol=0.02)
        for col in (1, 3):
            err = np.sqrt(np.mean((est[-10000:, col] - true[-10000:, col]) ** 2))
            ref = np.sqrt(np.mean((ref_est[-10000:, col] - ref_true[-10000:, col]) ** 2))
            assert err <= 1.1 * ref + 1e-3, (col, err, ref)


def test_six_states_are_observable_at_every_step():
    C = np.array([[1.0] + [0.0] * (N - 1), output_row(TABLE1)])
    for h in (1e-4, 1e-3, 2e-3):
        F, _ = model_matrices(h)
        obs = np.vstack([C @ np.linalg.matrix_power(F, k) for k in range(N)])
        assert np.linalg.matrix_rank(obs, tol=1e-12 * np.max(np.abs(obs))) == N


def test_the_covariance_converges_to_the_stationary_filter():
    """The time-varying filter's covariance, run long enough, is the stationary one: the
    posterior of the discrete algebraic Riccati equation's solution (scipy), to 1e-6
    relative (the bias drift made faster so that 40 s is long enough)."""
    h, q_bias = 1e-3, 1e-4
    obs = SuspensionObserver(TABLE1, q_bias=q_bias)
    for _ in range(40000):
        obs.update(h, 0.0, 0.0, 0.0)
    F, _, Q, R = noise(TABLE1, SensorSpec(), obs.q_road, q_bias, h, obs.leak)
    C = np.array([[1.0] + [0.0] * (N - 1), output_row(TABLE1)])
    Pp = sla.solve_discrete_are(F.T, C.T, Q, R)
    K = Pp @ C.T @ np.linalg.inv(C @ Pp @ C.T + R)
    P = (np.eye(N) - K @ C) @ Pp
    got = np.array(obs.P).reshape(N, N)
    assert np.max(np.abs(got - P)) <= 1e-6 * np.max(np.abs(P))


@pytest.mark.parametrize("kw, name", [({"spec": SensorSpec(sigma_zdef=0.0)}, "sigma_zdef"),
                                      ({"spec": SensorSpec(sigma_zs_ddot=0.0)},
                                       "sigma_zs_ddot"),
                                      ({"q_road": 0.0}, "q_road"), ({"leak": -1.0}, "leak"),
                                      ({"sigma_bias": 0.0}, "sigma_bias"),
                                      ({"q_bias": -1.0}, "q_bias")])
def test_bad_parameters_name_the_variable(kw, name):
    with pytest.raises(ValueError, match=name):
        SuspensionObserver(TABLE1, **kw)


def test_state_roundtrip():
    obs = SuspensionObserver(TABLE1)
    for k in range(10):
        obs.update(1e-3, 0.001 * k, 0.1, -0.3)
    s = obs.get_state()
    a = obs.update(1e-3, 0.02, 0.5, 1.0)
    obs.set_state(s)
    np.testing.assert_array_equal(obs.update(1e-3, 0.02, 0.5, 1.0), a)
    with pytest.raises(ValueError, match="finite"):
        obs.set_state({"x": [0.0, float("nan")] + [0.0] * 4, "P": [0.0] * 36})
