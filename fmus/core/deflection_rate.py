"""Kalman filter of the suspension deflection rate from the two accelerometers.

Kinematics only, no model of the car, the road or the damper (so no parameter to get
wrong): zdef'' = zs'' - zus'' exactly, whatever the road. State x = [zdef, zdef_dot, b],
b the bias of the measured relative acceleration a_m = zs_ddot_m - zus_ddot_m:

    zdef' = zdef_dot,  zdef_dot' = a_m - b - n_a,  b' = w_b,   zdef_m = zdef + n_z.

Sampled data (one sample of the three sensors per communication step h): between two
samples a_m is taken linear (trapezoid: zdef_dot gains h (a_prev + a) / 2, exact for a
piecewise-linear acceleration, no half-step lag), then the filter corrects with zdef_m.
n_a is white with the density of the accelerometers (r_acc per sample at H_REF, so
q_a = r_acc^2 H_REF, plus the rounding of a quantised accelerometer, q^2 / 12 per sample),
n_z white with the declared per-sample variance of the height sensor (r_zdef^2 H_REF / h +
q_zdef^2 / 12, fmus/core/sensors.py): the filter is the consistent discretisation of one
continuous-time filter and behaves the same at every step (bandwidth ~ (q_a / (r_zdef^2
H_REF))^(1/4), 71 rad/s at the default noise).

Besides the estimate, the posterior variance of zdef_dot (``var_rate``) is what the fault
estimator needs to correct for the errors-in-variables of its regressor
(fmus/core/damper_efficiency.py). Plain floats (3x3, hand-written): fast inside an FMU.
"""

from __future__ import annotations

import math

H_REF = 1e-3  # [s] sampling period at which the noise levels are per-sample std devs


def _positive(name: str, v: float, allow_zero: bool = False) -> float:
    v = float(v)
    if not (math.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)):
        rule = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} = {v!r} is not allowed: must be finite and {rule}")
    return v


class DeflectionRateFilter:
    """[zdef, zdef_dot, acceleration bias] from zdef_m and zs_ddot_m - zus_ddot_m."""

    def __init__(self, r_zdef: float, r_acc: float, q_bias: float, p_zdef0: float = 1e-3,
                 p_rate0: float = 1e-2, p_bias0: float = 0.1, quantum_zdef: float = 0.0,
                 quantum_acc: float = 0.0):
        self.r_zdef = _positive("r_zdef", r_zdef)
        self.r_acc = _positive("r_acc", r_acc)
        self.q_bias = _positive("q_bias", q_bias, allow_zero=True)
        self.quantum_zdef = _positive("quantum_zdef", quantum_zdef, allow_zero=True)
        self.quantum_acc = _positive("quantum_acc", quantum_acc, allow_zero=True)
        self.q_acc = self.r_acc**2 * H_REF  # [m^2/s^3] white-noise density of a_m
        self.x = [0.0, 0.0, 0.0]
        # P = [[p00, p01, p02], [., p11, p12], [., ., p22]] stored as 6 floats
        self.P = [_positive("p_zdef0", p_zdef0) ** 2, 0.0, 0.0,
                  _positive("p_rate0", p_rate0) ** 2, 0.0, _positive("p_bias0", p_bias0) ** 2]
        self.a_prev: float | None = None  # last sample of a_m (None: no sample yet)
        self.gain_rate = 0.0

    @property
    def zdef(self) -> float:
        return self.x[0]

    @property
    def rate(self) -> float:
        return self.x[1]

    @property
    def bias(self) -> float:
        return self.x[2]

    @property
    def bandwidth(self) -> float:
        """omega_n = (q_acc / r_zdef^2 H_REF)^(1/4) [rad/s] of the stationary filter; its
        rate error is correlated over about sqrt(2) / omega_n."""
        return (self.q_acc / (self.r_zdef**2 * H_REF)) ** 0.25

    @property
    def var_rate(self) -> float:
        """Posterior variance of zdef_dot [m^2/s^2]."""
        return self.P[3]

    def sample_variance(self, h: float) -> float:
        """Variance of one zdef_m sample at step h [m^2] (noise scaled with the rate, H_REF;
        rounding q^2 / 12)."""
        return self.r_zdef**2 * (H_REF / h) + self.quantum_zdef**2 / 12.0

    def acc_density(self, h: float) -> float:
        """White-noise density of a_m [m^2/s^3] at step h: the accelerometers' noise and
        their rounding (q^2 / 12 per sample, a density q^2 h / 12)."""
        return self.q_acc + self.quantum_acc**2 / 12.0 * h

    def step(self, h: float, zdef_m: float, a_m: float, jump: float = 0.0) -> None:
        """Predict from the previous sample to this one (h later), then correct with zdef_m.

        ``jump``: the known change of the acceleration right after the previous sample (a
        new force request takes effect there; the sample was taken before it). The first
        sample has no predecessor: the acceleration is taken constant."""
        z, v, b = self.x
        a0 = a_m if self.a_prev is None else self.a_prev + jump
        hh = h * h
        # mean: trapezoid in a, bias constant over the step
        z = z + h * v + hh / 6.0 * (2.0 * a0 + a_m) - 0.5 * hh * b
        v = v + 0.5 * h * (a0 + a_m) - h * b
        # covariance: F P F^T + Q, F = [[1, h, -h^2/2], [0, 1, -h], [0, 0, 1]]
        p00, p01, p02, p11, p12, p22 = self.P
        f02 = -0.5 * hh
        # rows of F P
        r00 = p00 + h * p01 + f02 * p02
        r01 = p01 + h * p11 + f02 * p12
        r02 = p02 + h * p12 + f02 * p22
        r11 = p11 - h * p12
        r12 = p12 - h * p22
        n00 = r00 + h * r01 + f02 * r02
        n01 = r01 - h * r02
        n02 = r02
        n11 = r11 - h * r12
        n12 = r12
        n22 = p22
        qa, qb = self.acc_density(h), self.q_bias
        h3 = hh * h
        n00 += qa * h3 / 3.0 + qb * hh * h3 / 20.0
        n01 += qa * hh / 2.0 + qb * hh * hh / 8.0
        n02 += -qb * h3 / 6.0
        n11 += qa * h + qb * h3 / 3.0
        n12 += -qb * hh / 2.0
        n22 += qb * h
        # correct with zdef_m (per-sample variance scaled with the rate)
        S = n00 + self.sample_variance(h)
        k0, k1, k2 = n00 / S, n01 / S, n02 / S
        self.gain_rate = k1  # weight of this sample's zdef_m noise in the rate estimate
        e = zdef_m - z
        self.x = [z + k0 * e, v + k1 * e, b + k2 * e]
        self.P = [n00 - k0 * n00, n01 - k0 * n01, n02 - k0 * n02,
                  n11 - k1 * n01, n12 - k1 * n02, n22 - k2 * n02]
        self.a_prev = float(a_m)

    def get_state(self) -> dict:
        return {"x": list(self.x), "P": list(self.P), "a_prev": self.a_prev}

    def set_state(self, d: dict) -> None:
        x = [float(v) for v in d["x"]]
        P = [float(v) for v in d["P"]]
        a_prev = None if d["a_prev"] is None else float(d["a_prev"])
        if len(x) != 3 or len(P) != 6 or not all(math.isfinite(v) for v in x + P):
            raise ValueError("deflection-rate filter state: x (3) and P (6) must be finite")
        if a_prev is not None and not math.isfinite(a_prev):
            raise ValueError("deflection-rate filter state: a_prev must be finite")
        self.x, self.P, self.a_prev = x, P, a_prev


def filtered_rate_error(f: DeflectionRateFilter, h: float,
                        coef: tuple[float, float, float, float, float]) -> tuple[float, float]:
    """(stationary posterior variance of the rate error e, variance of e passed through the
    biquad ``coef``) at the step h: how much of the rate error lies in the band of a
    low-passed regression (the bias state gives e low-frequency content). Discrete Lyapunov
    equation of the stationary error dynamics cascaded with the filter (numpy)."""
    import numpy as np

    hh = h * h
    F = np.array([[1.0, h, -0.5 * hh], [0.0, 1.0, -h], [0.0, 0.0, 1.0]])
    qa, qb = f.acc_density(h), f.q_bias
    Q = qa * np.array([[hh * h / 3.0, hh / 2.0, 0.0], [hh / 2.0, h, 0.0], [0.0, 0.0, 0.0]])
    Q += qb * np.array([[hh * hh * h / 20.0, hh * hh / 8.0, -hh * h / 6.0],
                        [hh * hh / 8.0, hh * h / 3.0, -hh / 2.0],
                        [-hh * h / 6.0, -hh / 2.0, h]])
    R = f.sample_variance(h)
    # stationary prior covariance: the filter Riccati equation P = F P F^T - F P H^T
    # (H P H^T + R)^-1 H P F^T + Q by the structure-preserving doubling algorithm
    Hm = np.array([[1.0, 0.0, 0.0]])
    A, G, X = F.T.copy(), Hm.T @ Hm / R, Q.copy()
    eye = np.eye(3)
    for _ in range(200):
        W = np.linalg.solve(eye + G @ X, eye)  # (I + G X)^-1
        A_new = A @ W @ A
        G_new = G + A @ W @ G @ A.T
        X_new = X + A.T @ X @ W @ A
        done = np.max(np.abs(X_new - X)) <= 1e-14 * np.max(np.abs(X_new))
        A, G, X = A_new, G_new, X_new
        if done:
            break
    Pm = 0.5 * (X + X.T)
    K = Pm[:, 0] / (Pm[0, 0] + R)
    IKH = np.eye(3) - np.outer(K, [1.0, 0.0, 0.0])
    b0, b1, b2, a1, a2 = coef
    # X_k = [eps_k (3), s1_k, s2_k]; eps_k = A eps_k-1 + IKH w_k + K n_k; y_k = b0 e_k + s1_k-1
    A = IKH @ F
    Phi = np.zeros((5, 5))
    Phi[:3, :3] = A
    ce = np.array([b1 - a1 * b0, b2 - a2 * b0])  # s_k = ce e_k + Ss s_k-1
    Ss = np.array([[-a1, 1.0], [-a2, 0.0]])
    Phi[3:, :3] = np.outer(ce, A[1, :])
    Phi[3:, 3:] = Ss
    G = np.zeros((5, 4))
    G[:3, :3] = IKH
    G[:3, 3] = K
    G[3:, :] = np.outer(ce, G[1, :])
    W = np.zeros((4, 4))
    W[:3, :3] = Q
    W[3, 3] = R
    V = G @ W @ G.T
    n = 5
    C = np.linalg.solve(np.eye(n * n) - np.kron(Phi, Phi), V.reshape(-1)).reshape(n, n)
    # y_k = b0 e_k + s1_k-1, e_k = A[1] eps_k-1 + noise: cov via the previous state
    Cp = C  # stationary: the covariance of X_k-1 is C as well
    e_row = np.zeros(5)
    e_row[:3] = A[1, :]
    y_row = b0 * e_row + np.array([0.0, 0.0, 0.0, 1.0, 0.0])
    var_y = float(y_row @ Cp @ y_row + b0 * b0 * (G[1, :] @ W @ G[1, :]))
    return float(C[1, 1]), var_y
