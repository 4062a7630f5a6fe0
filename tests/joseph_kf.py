"""The paper-mode estimator's Kalman filter as it was before the speed-up (one filter at a
time): the reference that the tests of the Riccati form compare against."""

from __future__ import annotations

import numpy as np

from fmus.core.fafe import FafeEstimator, N


def joseph_step(est: FafeEstimator, s, P, y, R, h: float, Fc: float, smooth: bool):
    """One filter of ``est`` over one step: correction on y = (zdef, zdef_dot) in Joseph
    form, alpha projected onto [0, 1], prediction with the step's operators (the road
    filter's if ``smooth``), symmetrised, P_alpha capped at ``gamma``. Returns (s, P)."""
    e = np.array([y[0] - s[0], y[1] - s[1]])
    (a, b), (c, d) = (P[:2, :2] + R).tolist()
    r = 1.0 / (a * d - b * c)
    K = P[:, :2] @ np.array([[d * r, -b * r], [-c * r, a * r]])
    s = s + K @ e
    IKC = np.eye(N)
    IKC[:, :2] -= K
    P = IKC @ P @ IKC.T + K @ R @ K.T
    s[N - 1] = min(max(s[N - 1], 0.0), 1.0)
    Phi0, bFd, Q = est._discrete(h, smooth)
    Phi = Phi0.copy()
    Phi[:N - 1, N - 1] = bFd * Fc
    s = Phi @ s
    P = Phi @ P @ Phi.T + Q
    P = 0.5 * (P + P.T)
    P[N - 1, N - 1] = min(P[N - 1, N - 1], est.tuning["gamma"])
    return s, P
