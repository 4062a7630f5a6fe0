"""The controller's state observer: road-relative suspension states from the three sensors.

Pure numerical core (stdlib + numpy). It estimates the controller's coordinates
x = [zdef, zs_dot, zt, zus_dot] (synthesis/generalized_plant.py) from what a car measures
(fmus/core/sensors.py): the deflection zdef_m, the body acceleration zs_ddot_m and the wheel
acceleration zus_ddot_m. It needs neither the damper force nor the fault: the two
accelerations are the inputs of a kinematic model, so a leaking damper, a wrong force model
or the estimator's alpha_hat cannot bias it.

Kinematic model (exact for any damper force, up to the leak):

    zdef' = zs_dot - zus_dot,  zs_dot' = zs_ddot - l zs_dot,  zt' = zus_dot - zr_dot,
    zus_dot' = zus_ddot - l zus_dot

with the unknown road rate zr_dot as white process noise of density ``q_road`` (the rate of
an ISO 8608 road is white at constant speed). Measurements: zdef_m and the tyre deflection
from the force balance of the two masses, ms zs_ddot + mus zus_ddot = -kt zt (the tyre is the
only external force around the static equilibrium), so zt_m = -(ms a_s + mus a_us) / kt. Both
absolute velocities are observable through zt, but only weakly (the road rate is unknown):
the leak l = 2 pi 0.1 Hz (``leak``) makes the velocity integrators forget what the
accelerometers' bias would accumulate, the standard skyhook-velocity estimate (a leaky
integration of the body accelerometer); a constant bias b then gives a bounded velocity
offset (at most b / l), and motion at the body mode (1.5 Hz) is estimated within 0.3 %
in gain and 4 degrees in phase by the leak.

Discretisation at the communication step h (accelerations held over the step): the exact
zero-order hold F = exp(A h), G = int_0^h exp(A s) ds B. Noise of constant density: a
sample's variance is sigma^2 H_REF / h (fmus/core/sensors.py), so the filter is a consistent
discretisation at any step. The gain is the steady-state Kalman gain (Riccati recursion
iterated to convergence, cached per step size); the accelerometer noise enters as process
noise. The correlation between zt_m and the process noise (the same acceleration samples)
is neglected.

Step semantics: ``update(h, y)`` with y = (zdef_m, zs_ddot_m, zus_ddot_m) sampled at t
predicts the last estimate over the step [t - h, t] with the new accelerations held (a sample
taken at t, just before the controller's next request, carries the force applied over that
step; the one of t - h still carried the request before), then corrects with zdef_m and zt_m
and returns x(t | t).
"""

from __future__ import annotations

import math

import numpy as np

from . import native
from .lpv_controller import zoh
from .model import QuarterCarParameters
from .sensors import DEFAULT_SIGMA, H_REF

DEFAULT_Q_ROAD = 1e-3  # [m^2/s] density of the road rate's white-noise model
DEFAULT_LEAK = 2.0 * math.pi * 0.1  # [1/s] leak of the two velocity integrators
_B = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
_C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
_CACHE_SIZE = 16


def _check_positive(name: str, value: float, unit: str) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} = {value!r} is not allowed: must be finite and > 0 {unit}")
    return float(value)


def model_matrices(h: float, leak: float = DEFAULT_LEAK) -> tuple[np.ndarray, np.ndarray]:
    """(F, G) of the kinematic model at step h, accelerations held over the step."""
    A = np.array([[0.0, 1.0, 0.0, -1.0], [0.0, -leak, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                  [0.0, 0.0, 0.0, -leak]])
    return zoh(A, _B, h)


def _noise(p: QuarterCarParameters, sigma: tuple[float, float, float], q_road: float,
           h: float, leak: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(F, Q, R) of the kinematic model at step h: transition, process and measurement
    noise covariances (module docstring)."""
    s_zdef, s_as, s_aus = sigma
    F, G = model_matrices(h, leak)
    k = H_REF / h
    Sa = np.diag([s_as * s_as * k, s_aus * s_aus * k])
    Q = G @ Sa @ G.T
    Q[2, 2] += q_road * h
    s_zt = math.hypot(p.ms * s_as, p.mus * s_aus) / p.kt
    R = np.diag([s_zdef * s_zdef * k, s_zt * s_zt * k])
    return F, Q, R


def steady_gain(p: QuarterCarParameters, sigma: tuple[float, float, float], q_road: float,
                h: float, leak: float = DEFAULT_LEAK, iterations: int = 64,
                rtol: float = 1e-15) -> np.ndarray:
    """Steady-state Kalman gain L (4 x 2) of the kinematic model at step h.

    The prior covariance P solves the filter's algebraic Riccati equation
    P = F P (I + C' R^-1 C P)^-1 F' + Q, solved by the structure-preserving doubling
    algorithm (Chu, Fan, Lin 2005: A_k+1 = A_k W A_k, G_k+1 = G_k + A_k W G_k A_k',
    H_k+1 = H_k + A_k' H_k W A_k, W = (I + G_k H_k)^-1, from A = F', G = C' R^-1 C, H = Q;
    H_k is the Riccati recursion's iterate 2^k from P = 0), converged in ~15 doublings
    where the plain recursion needs ~2 10^4 steps at 1 ms (its leak-slow mode) and more at
    shorter steps. Then L = P C' (C P C' + R)^-1."""
    F, Q, R = _noise(p, sigma, q_road, h, leak)
    eye = np.eye(4)
    A, G, H = F.T.copy(), _C.T @ np.linalg.inv(R) @ _C, Q.copy()
    for _ in range(iterations):
        W = np.linalg.inv(eye + G @ H)
        AW = A @ W
        H_next = H + A.T @ H @ W @ A
        G = G + AW @ G @ A.T
        A = AW @ A
        H_next = 0.5 * (H_next + H_next.T)
        G = 0.5 * (G + G.T)
        done = np.max(np.abs(H_next - H)) <= rtol * np.max(np.abs(H_next))
        H = H_next
        if done:
            break
    else:
        raise ValueError(f"the observer's Riccati equation did not converge at h = {h!r} s")
    S = _C @ H @ _C.T + R
    return H @ _C.T @ np.linalg.inv(S)


# Gains by (p, sigma, q_road, h, leak), shared by the instances of a process (a sweep
# worker re-instantiates the FMU for every run).
_SHARED: dict[tuple, tuple] = {}


class SuspensionObserver:
    """Kalman filter of [zdef, zs_dot, zt, zus_dot] from the three sensors (module doc)."""

    def __init__(self, p: QuarterCarParameters,
                 sigma: tuple[float, float, float] = (DEFAULT_SIGMA["zdef"],
                                                      DEFAULT_SIGMA["zs_ddot"],
                                                      DEFAULT_SIGMA["zus_ddot"]),
                 q_road: float = DEFAULT_Q_ROAD, leak: float = DEFAULT_LEAK):
        problems = p.problems()
        if problems:
            raise ValueError("; ".join(problems))
        names = ("sigma_zdef", "sigma_zs_ddot", "sigma_zus_ddot")
        units = ("m", "m/s2", "m/s2")
        self.sigma = tuple(_check_positive(n, v, u) for n, v, u in zip(names, sigma, units))
        self.q_road = _check_positive("q_road", q_road, "m2/s")
        self.leak = _check_positive("leak", leak, "1/s")
        self.p = p
        self.x = (0.0, 0.0, 0.0, 0.0)  # the last estimate x(t | t)
        self._gains: dict[float, tuple] = {}  # (F, G, L) rows per step (see _model)
        self._k = native.KERNELS  # the compiled update (fmus/core/native.py), or None
        self._fgl: dict[float, np.ndarray] = {}  # F, G, L rows in one array per step

    def _model(self, h: float):
        """Per step h: the rows of F, G and L as tuples of floats (scalar code in update)."""
        hit = self._gains.get(h)
        if hit is None:
            key = (self.p, self.sigma, self.q_road, h, self.leak)
            hit = _SHARED.get(key)
            if hit is None:
                F, G = model_matrices(h, self.leak)
                L = steady_gain(self.p, self.sigma, self.q_road, h, self.leak)
                hit = (tuple(map(tuple, F.tolist())), tuple(map(tuple, G.tolist())),
                       tuple(map(tuple, L.tolist())))
                if len(_SHARED) >= _CACHE_SIZE:
                    _SHARED.clear()
                _SHARED[key] = hit
            if len(self._gains) >= _CACHE_SIZE:
                self._gains.clear()
            self._gains[h] = hit
        return hit

    def tyre_deflection(self, zs_ddot: float, zus_ddot: float) -> float:
        """zt from the force balance of the two masses, ms zs_ddot + mus zus_ddot = -kt zt."""
        p = self.p
        return -(p.ms * zs_ddot + p.mus * zus_ddot) / p.kt

    def update(self, h: float, zdef_m: float, zs_ddot_m: float,
               zus_ddot_m: float) -> tuple[float, float, float, float]:
        """Predict over the last step with the accelerations sampled now, correct with the
        samples; returns x(t | t) (module docstring)."""
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"h = {h!r} is not allowed: must be finite and > 0")
        if self._k is not None:  # the same operations in C (bit-identical)
            fgl = self._fgl.get(h)
            if fgl is None:
                if len(self._fgl) >= _CACHE_SIZE:
                    self._fgl.clear()
                fgl = self._fgl[h] = np.array(
                    [v for part in self._model(float(h)) for row in part for v in row])
            p = self.p
            x0, x1, x2, x3 = self.x
            self.x = self._k.observer_step(fgl, x0, x1, x2, x3, zdef_m, zs_ddot_m,
                                           zus_ddot_m, p.ms, p.mus, p.kt)
            return self.x
        F, G, L = self._model(float(h))
        x0, x1, x2, x3 = self.x
        a0, a1 = float(zs_ddot_m), float(zus_ddot_m)
        # xp = F x + G a, then x = xp + L (y - C xp), y = (zdef_m, zt_m), C xp = (xp0, xp2)
        xp = [f0 * x0 + f1 * x1 + f2 * x2 + f3 * x3 + g0 * a0 + g1 * a1
              for (f0, f1, f2, f3), (g0, g1) in zip(F, G)]
        e0 = zdef_m - xp[0]
        e1 = self.tyre_deflection(a0, a1) - xp[2]
        self.x = tuple(v + l0 * e0 + l1 * e1 for v, (l0, l1) in zip(xp, L))
        return self.x

    def get_state(self) -> dict:
        return {"x": [float(v) for v in self.x]}

    def set_state(self, d: dict) -> None:
        x = [float(v) for v in d["x"]]
        if len(x) != 4 or not all(math.isfinite(v) for v in x):
            raise ValueError("observer state: x must be 4 finite numbers")
        self.x = tuple(x)
