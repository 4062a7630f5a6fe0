"""The controller's observer: road-relative states from the three sensors only."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.core.model import TABLE1
from fmus.core.quarter_car import QuarterCar
from fmus.core.road import Iso8608Road, bump
from fmus.core.sensors import Sensors
from fmus.core.suspension_observer import SuspensionObserver, model_matrices, steady_gain

SIGMA = (1e-4, 0.05, 0.5)


def _run(road, T, h=1e-3, sigma=SIGMA, bias=(0.0, 0.0, 0.0), alpha=0.5, seed=3):
    """A passive c0 car with a leaking damper; returns (true x, estimated x) per sample."""
    car = QuarterCar(TABLE1)
    sens = Sensors(sigma, bias, (0.0, 0.0, 0.0), seed)
    obs = SuspensionObserver(TABLE1)
    true, est = [], []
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
        true.append((x[0] - x[2], x[1], x[2] - zr1, x[3]))
    return np.array(true), np.array(est)


def _rel_err(true, est):
    return np.sqrt(np.mean((est - true) ** 2, axis=0)) / np.sqrt(np.mean(true ** 2, axis=0))


def test_tyre_deflection_from_the_force_balance():
    """ms zs_ddot + mus zus_ddot = -kt zt for any damper force: exact, whatever alpha."""
    car, obs = QuarterCar(TABLE1, x0=(0.01, 0.2, -0.004, -0.5)), SuspensionObserver(TABLE1)
    for F, alpha, zr in ((0.0, 1.0, 0.0), (800.0, 0.3, 0.002), (-2000.0, 0.7, -0.01)):
        a = car.accelerations(zr, F, alpha)
        assert obs.tyre_deflection(*a) == pytest.approx(car.x[2] - zr, rel=1e-12)


def test_estimates_track_the_true_state_with_sensor_noise():
    """Paper bump and an ISO C road, default noise, a 50 % leak the observer knows nothing
    about (RMS error / RMS value, measured: zdef 0.4 % / 1.0 %, zs_dot 8 % / 10 % (the
    leak, a 0.1 Hz high-pass, sees the slow part of the motion), zt 10 % / 3 %, zus_dot
    14 % / 7 %)."""
    rows = [(lambda t: bump(t, 0.03, 1.0, 0.5), 4.0),
            (Iso8608Road("C", 60.0, 1), 6.0)]
    for road, T in rows:
        true, est = _run(road, T)
        e = _rel_err(true, est)
        assert e[0] < 0.02 and e[1] < 0.12, e
        assert e[2] < 0.12 and e[3] < 0.16, e


def test_same_behaviour_at_half_one_and_two_ms():
    """Noise of constant density and a consistent discretisation: the error barely depends
    on the step."""
    road = Iso8608Road("C", 60.0, 2)
    errs = [_rel_err(*_run(road, 4.0, h=h))[:2] for h in (5e-4, 1e-3, 2e-3)]
    for e in errs:
        np.testing.assert_allclose(e, errs[1], rtol=0.5, atol=0.01)


@pytest.mark.parametrize("bias", [0.05, 0.2])
def test_accelerometer_bias_gives_a_bounded_error_not_a_drift(bias):
    """A constant bias on both accelerometers: the leaky velocity integrators settle at an
    offset below bias / leak instead of drifting away."""
    true, est = _run(lambda t: (0.0, 0.0), 30.0, sigma=(1e-9, 1e-9, 1e-9),
                     bias=(0.0, bias, bias))
    err = np.abs(est - true)
    obs = SuspensionObserver(TABLE1)
    for col in (1, 3):
        assert np.max(err[-5000:, col]) < bias / obs.leak, col
        assert np.max(err[-5000:, col]) <= 1.01 * np.max(err[-15000:-10000, col])  # settled


def test_gain_is_a_stable_steady_state_filter():
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    for h in (5e-4, 1e-3, 2e-3):
        L = steady_gain(TABLE1, SIGMA, 1e-3, h)
        F, _ = model_matrices(h)
        assert np.max(np.abs(np.linalg.eigvals((np.eye(4) - L @ C) @ F))) < 1.0


@pytest.mark.parametrize("kw, name", [({"sigma": (0.0, 0.05, 0.5)}, "sigma_zdef"),
                                      ({"sigma": (1e-4, -1.0, 0.5)}, "sigma_zs_ddot"),
                                      ({"q_road": 0.0}, "q_road"), ({"leak": -1.0}, "leak")])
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
    with pytest.raises(ValueError, match="4 finite"):
        obs.set_state({"x": [0.0, float("nan"), 0.0, 0.0]})


def _recursion_gain(h: float, tol: float = 1e-15, max_steps: int = 400000) -> np.ndarray:
    """The Riccati recursion of the filter iterated until the gain stops moving."""
    from fmus.core.suspension_observer import _noise

    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    F, Q, R = _noise(TABLE1, SIGMA, 1e-3, h, SuspensionObserver(TABLE1).leak)
    P, L = Q.copy(), np.zeros((4, 2))
    for _ in range(max_steps):
        L_new = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        P = F @ (np.eye(4) - L_new @ C) @ P @ F.T + Q
        P = 0.5 * (P + P.T)
        if np.max(np.abs(L_new - L)) < tol:
            return L_new
        L = L_new
    raise AssertionError(f"the recursion did not converge at h = {h}")


@pytest.mark.parametrize("h", [1e-3, 2e-3])
def test_doubling_gain_is_the_fixed_point_of_the_recursion(h):
    """The doubling solution equals the plain Riccati recursion run to convergence, to
    1e-9 relative (seen: 1.7e-13 at 1 ms, 4e-14 at 2 ms; the former 20000-step recursion
    was 1.7e-11 from the doubling gain at 1 ms, but had not converged at 0.5 ms, 1.7e-6,
    nor at 0.1 ms, 11 %)."""
    L = steady_gain(TABLE1, SIGMA, 1e-3, h)
    ref = _recursion_gain(h)
    assert np.max(np.abs(L - ref)) <= 1e-9 * np.max(np.abs(ref))
