"""The controller's state observer: road-relative suspension states from the three sensors.

Pure numerical core (stdlib + numpy). It estimates the controller's coordinates
x = [zdef, zs_dot, zt, zus_dot] (synthesis/generalized_plant.py) from what a car measures
(fmus/core/sensors.py): the deflection zdef_m, the body acceleration zs_ddot_m and the wheel
acceleration zus_ddot_m. It needs neither the damper force nor the fault: the two
accelerations are the inputs of a kinematic model, so a leaking damper, a wrong force model
or the estimator's alpha_hat cannot bias it.

Kinematic model (exact for any damper force, up to the leak), with the constant biases
b_s, b_us of the two accelerometers as states (a MEMS accelerometer's offset, or the
component of gravity on a slope, is what a car's accelerometer carries; left unestimated, a
bias b becomes a velocity offset b / l and a steady force request):

    zdef' = zs_dot - zus_dot,  zs_dot' = zs_ddot_m - b_s - l zs_dot,  zt' = zus_dot - zr_dot,
    zus_dot' = zus_ddot_m - b_us - l zus_dot,  b_s' = w_s,  b_us' = w_us

with the unknown road rate zr_dot as white process noise of density ``q_road`` (the rate of
an ISO 8608 road is white at constant speed) and the biases' slow drift w of density
``q_bias``. Measurements: zdef_m and the tyre deflection from the force balance of the two
masses, ms zs'' + mus zus'' = -kt zt (the tyre is the only external force around the static
equilibrium), which the biased accelerometers give as

    zt_m = -(ms zs_ddot_m + mus zus_ddot_m) / kt = zt - (ms b_s + mus b_us) / kt + noise.

The six states are observable (rank 6 at every step): zdef fixes zs_dot - zus_dot, and a
tyre deflection that does not drift away fixes the wheel's mean velocity (a road does not
rise for ever), so a constant measured acceleration is a bias. The leak l = 2 pi 0.1 Hz
(``leak``) keeps the velocity integrators from wandering with the road-rate noise, the
standard skyhook-velocity estimate (motion at the body mode, 1.5 Hz, is estimated within
0.3 % in gain and 4 degrees in phase by it).

Discretisation at the communication step h (accelerations held over the step): the exact
zero-order hold F = exp(A h), G = int_0^h exp(A s) ds B. Noise of constant density: a
sample's variance is sigma^2 H_REF / h + q^2 / 12 (the declared SensorSpec,
fmus/core/sensors.py), so the filter is a consistent discretisation at any step. The gain
is that of the time-varying Kalman filter (covariance propagated at every sample from a
prior with the biases unknown, ``sigma_bias``): it learns the biases in the first seconds
and then holds them with the small gain of a nearly constant state; the accelerometer noise
enters as process noise. The correlation between zt_m and the process noise (the same
acceleration samples) is neglected.

Step semantics: ``update(h, y)`` with y = (zdef_m, zs_ddot_m, zus_ddot_m) sampled at t
predicts the last estimate over the step [t - h, t] with the new accelerations held (a sample
taken at t, just before the controller's next request, carries the force applied over that
step; the one of t - h still carried the request before), then corrects with zdef_m and zt_m
and returns the controller's x(t | t) = [zdef, zs_dot, zt, zus_dot].

With the compiled kernels the update is ``observer_step`` of _kernels.c, the same scalar
operations in the same order (bit-identical, tests/cores/test_kernels.py).
"""

from __future__ import annotations

import math

import numpy as np

from . import native
from .lpv_controller import zoh
from .model import QuarterCarParameters
from .sensors import DEFAULT_SPEC, SensorSpec

DEFAULT_Q_ROAD = 1e-3  # [m^2/s] density of the road rate's white-noise model
DEFAULT_LEAK = 2.0 * math.pi * 0.1  # [1/s] leak of the two velocity integrators
DEFAULT_SIGMA_BIAS = 0.05  # [m/s^2] prior std of each accelerometer's bias (calibrated MEMS)
DEFAULT_Q_BIAS = 1e-8  # [m^2/s^5] drift density of each bias
N = 6  # [zdef, zs_dot, zt, zus_dot, b_s, b_us]
# prior std of the first four states: a car starting near its equilibrium, at rest
_P0 = (5e-3, 0.1, 1e-3, 0.1)
_CACHE_SIZE = 16


def _check(name: str, value: float, unit: str, zero_ok: bool = False) -> float:
    ok = isinstance(value, (int, float)) and math.isfinite(value) and (
        value >= 0.0 if zero_ok else value > 0.0)
    if not ok:
        rule = ">= 0" if zero_ok else "> 0"
        raise ValueError(f"{name} = {value!r} is not allowed: must be finite and {rule} "
                         f"{unit}")
    return float(value)


def model_matrices(h: float, leak: float = DEFAULT_LEAK) -> tuple[np.ndarray, np.ndarray]:
    """(F, G) of the kinematic model at step h, accelerations held over the step."""
    A = np.zeros((N, N))
    A[0, 1], A[0, 3], A[1, 1], A[1, 4] = 1.0, -1.0, -leak, -1.0
    A[2, 3], A[3, 3], A[3, 5] = 1.0, -leak, -1.0
    B = np.zeros((N, 2))
    B[1, 0] = B[3, 1] = 1.0
    return zoh(A, B, h)


def output_row(p: QuarterCarParameters) -> tuple[float, ...]:
    """The row of zt_m in the state: zt - (ms b_s + mus b_us) / kt."""
    return (0.0, 0.0, 1.0, 0.0, -p.ms / p.kt, -p.mus / p.kt)


def noise(p: QuarterCarParameters, spec: SensorSpec, q_road: float, q_bias: float,
          h: float, leak: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(F, G, Q, R) of the kinematic model at step h: transition, input, process and
    measurement noise covariances (module docstring), from the declared sensors."""
    F, G = model_matrices(h, leak)
    v_as, v_aus = spec.variance("zs_ddot", h), spec.variance("zus_ddot", h)
    Q = G @ np.diag([v_as, v_aus]) @ G.T
    Q[2, 2] += q_road * h
    Q[4, 4] += q_bias * h
    Q[5, 5] += q_bias * h
    Q = 0.5 * (Q + Q.T)
    v_zt = (p.ms * p.ms * v_as + p.mus * p.mus * v_aus) / (p.kt * p.kt)
    return F, G, Q, np.diag([spec.variance("zdef", h), v_zt])


# Models by (p, spec, q_road, q_bias, h, leak), shared by the instances of a process (a
# sweep worker re-instantiates the FMU for every run).
_SHARED: dict[tuple, tuple] = {}


class SuspensionObserver:
    """Kalman filter of [zdef, zs_dot, zt, zus_dot, b_s, b_us] from the three sensors
    (module docstring)."""

    def __init__(self, p: QuarterCarParameters, spec: SensorSpec = DEFAULT_SPEC,
                 q_road: float = DEFAULT_Q_ROAD, leak: float = DEFAULT_LEAK,
                 sigma_bias: float = DEFAULT_SIGMA_BIAS, q_bias: float = DEFAULT_Q_BIAS):
        problems = p.problems()
        if problems:
            raise ValueError("; ".join(problems))
        for name, unit in (("sigma_zdef", "m"), ("sigma_zs_ddot", "m/s2"),
                           ("sigma_zus_ddot", "m/s2")):
            _check(name, getattr(spec, name), unit)
        self.spec = spec
        self.q_road = _check("q_road", q_road, "m2/s")
        self.leak = _check("leak", leak, "1/s")
        self.sigma_bias = _check("sigma_bias", sigma_bias, "m/s2")
        self.q_bias = _check("q_bias", q_bias, "m2/s5", zero_ok=True)
        self.p = p
        self.c = output_row(p)
        self.reset()
        self._models: dict[float, tuple] = {}  # (F, G, Q, R) rows per step (see _model)
        self._k = native.KERNELS  # the compiled update (fmus/core/native.py), or None
        self._fgqr: dict[float, np.ndarray] = {}  # the same in one array per step

    def reset(self) -> None:
        """Back to the prior: at rest, the biases unknown."""
        self.xb = [0.0] * N  # the last estimate x(t | t), biases included
        self.P = [0.0] * (N * N)
        for i, sd in enumerate(_P0 + (self.sigma_bias, self.sigma_bias)):
            self.P[i * N + i] = sd * sd

    @property
    def x(self) -> tuple[float, float, float, float]:
        """The controller's states [zdef, zs_dot, zt, zus_dot] of the last estimate, as
        Python floats (the loader's fast path serves outputs of exactly that type)."""
        xb = self.xb
        return tuple(xb[:4].tolist() if isinstance(xb, np.ndarray) else xb[:4])

    @property
    def rate_variance(self) -> float:
        """Posterior variance of the deflection-rate estimate zs_dot - zus_dot [m2/s2]."""
        P = self.P
        return float(P[1 * N + 1] + P[3 * N + 3] - 2.0 * P[1 * N + 3])

    @property
    def bias(self) -> tuple[float, float]:
        """The estimated biases (b_s, b_us) of the body and wheel accelerometers [m/s2]."""
        return self.xb[4], self.xb[5]

    def _model(self, h: float):
        """Per step h: F, G, Q, R as tuples of floats (scalar code in update)."""
        hit = self._models.get(h)
        if hit is None:
            key = (self.p, self.spec, self.q_road, self.q_bias, h, self.leak)
            hit = _SHARED.get(key)
            if hit is None:
                F, G, Q, R = noise(self.p, self.spec, self.q_road, self.q_bias, h, self.leak)
                hit = (tuple(F.ravel().tolist()), tuple(G.ravel().tolist()),
                       tuple(Q.ravel().tolist()), (float(R[0, 0]), float(R[1, 1])))
                if len(_SHARED) >= _CACHE_SIZE:
                    _SHARED.clear()
                _SHARED[key] = hit
            if len(self._models) >= _CACHE_SIZE:
                self._models.clear()
            self._models[h] = hit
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
        h = float(h)
        if self._k is not None:  # the same operations in C (bit-identical)
            fgqr = self._fgqr.get(h)
            if fgqr is None:
                if len(self._fgqr) >= _CACHE_SIZE:
                    self._fgqr.clear()
                F, G, Q, R = self._model(h)
                fgqr = self._fgqr[h] = np.array(F + G + Q + R + self.c)
            if not isinstance(self.xb, np.ndarray):
                self.xb, self.P = np.array(self.xb), np.array(self.P)
            self._k.observer_step(fgqr, self.xb, self.P, zdef_m, zs_ddot_m, zus_ddot_m,
                                  self.tyre_deflection(zs_ddot_m, zus_ddot_m))
            return self.x
        F, G, Q, R = self._model(h)
        c = self.c
        x, P = list(self.xb), list(self.P)
        a0, a1 = float(zs_ddot_m), float(zus_ddot_m)
        # predict: xp = F x + G a, Pp = F P F' + Q
        xp = [0.0] * N
        for i in range(N):
            acc = 0.0
            for j in range(N):
                acc += F[i * N + j] * x[j]
            xp[i] = acc + G[2 * i] * a0 + G[2 * i + 1] * a1
        FP = [0.0] * (N * N)
        for i in range(N):
            for j in range(N):
                acc = 0.0
                for k in range(N):
                    acc += F[i * N + k] * P[k * N + j]
                FP[i * N + j] = acc
        Pp = [0.0] * (N * N)
        for i in range(N):
            for j in range(i, N):
                acc = 0.0
                for k in range(N):
                    acc += FP[i * N + k] * F[j * N + k]
                Pp[i * N + j] = Pp[j * N + i] = acc + Q[i * N + j]
        # correct with y = (zdef_m, zt_m): C = [e_0; c]
        PC0 = [Pp[i * N] for i in range(N)]
        PC1 = [0.0] * N
        for i in range(N):
            acc = 0.0
            for j in range(N):
                acc += Pp[i * N + j] * c[j]
            PC1[i] = acc
        s00 = PC0[0] + R[0]
        s01 = PC1[0]
        acc = 0.0
        for j in range(N):
            acc += c[j] * PC1[j]
        s11 = acc + R[1]
        det = s00 * s11 - s01 * s01
        i00, i01, i11 = s11 / det, -s01 / det, s00 / det
        e0 = float(zdef_m) - xp[0]
        acc = 0.0
        for j in range(N):
            acc += c[j] * xp[j]
        e1 = self.tyre_deflection(a0, a1) - acc
        K0 = [PC0[i] * i00 + PC1[i] * i01 for i in range(N)]
        K1 = [PC0[i] * i01 + PC1[i] * i11 for i in range(N)]
        self.xb = [xp[i] + K0[i] * e0 + K1[i] * e1 for i in range(N)]
        for i in range(N):
            for j in range(i, N):
                Pp[i * N + j] = Pp[j * N + i] = Pp[i * N + j] - (K0[i] * PC0[j]
                                                                 + K1[i] * PC1[j])
        self.P = Pp
        return self.x

    def get_state(self) -> dict:
        return {"x": [float(v) for v in self.xb], "P": [float(v) for v in self.P]}

    def set_state(self, d: dict) -> None:
        x, P = [float(v) for v in d["x"]], [float(v) for v in d["P"]]
        if len(x) != N or len(P) != N * N or not all(math.isfinite(v) for v in x + P):
            raise ValueError(f"observer state: x must be {N} and P {N * N} finite numbers")
        if isinstance(self.xb, np.ndarray):
            self.xb[:], self.P[:] = x, P
        else:
            self.xb, self.P = x, P
