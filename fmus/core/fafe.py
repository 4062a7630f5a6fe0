"""Fault (damper efficiency) estimator: the adaptive observer actually used (section 3).

Pure numerical core (stdlib + numpy). ``design`` is ``artifact["observer"]``.

Why not Theorem 1 as written: with y = [zdef, zdef_dot] no Hurwitz unknown-input observer
decoupling the road exists and (8) cannot hold (synthesis/observer_theorem1.py). Kept idea:
an adaptive observer driven by y and the known commanded force, the fault written as
f = (alpha - 1) Fc with Fc = proj_D(F_req) the healthy-damper force, so the delivered force is
alpha Fc with Fc a *known regressor*; alpha is estimated directly, projected onto [0, 1], and
is well defined at Fc = 0 (no division).

Model (road-relative coordinates, observable from y): s = [zdef, zdef_dot, zt = zus - zr,
zus_dot], s' = A0 s + bF alpha Fc + br zr_dot, alpha' = 0 (+ slow drift). The road rate is the
unknown input (zero outside the bump). The estimator is the Kalman filter of the LTV system
[s; alpha] with the known, time-varying input matrix bF Fc(t): the update of alpha is
K_alpha(t) e_y, a gain on the output error whose zdef_dot part acts on d/dt e_zdef -- the
proportional + integral shape of (9)-(10), with the learning rate set by the covariance.
Error dynamics: exponentially stable under uniform complete observability, i.e. while Fc is
persistently exciting (Anderson & Moore); when Fc = 0 the state error still decays (the s
part is an LTI observable pair) and the alpha error stays constant (alpha is invisible).

Robustness to the unknown road (deviation: unknown-input gate). With y = [zdef, zdef_dot] the
road and the fault enter the same channel, so alpha is not identifiable while the road moves; an
ungated filter lets alpha absorb the bump (alpha_hat hits 0 and 1 in turn). Two copies of the
filter run on the same data: the *detector* (alpha always free, flat road) and the *output
filter*. The detector's prior output error, normalised by the noise levels at H_REF,
z = (e_zdef / r_zdef)^2 + (e_zdef_dot / r_zdef_dot)^2 (a continuous-time signal, independent of
the step), flags the unknown input when z > ``z_gate``; the output filter's alpha update is then
frozen (alpha row of the gain set to 0, Joseph form keeps P consistent) until ``t_hold`` after
the last detection, and its road-rate intensity is raised to ``q_road_gate`` so the state part,
not alpha, absorbs the road. Alpha errors are seen by the detector (which adapts its own alpha
and becomes consistent again), so the gate reopens after the bump and the output filter
re-learns alpha. P_alpha is capped at ``gamma`` (bounded forgetting: no huge gain after a
long rest). The noise levels are chosen so that the filter poles stay well below 1/h at the
communication steps used (the estimate converges with the step).

Step semantics: step(h, y, F_req) first corrects with the measurement y at t, then predicts
to t + h with Fc = proj_D(F_req, zdef_dot) held. outputs() returns the current (predicted)
estimate: alpha_hat and the states have no direct feedthrough; f_hat = (alpha_hat - 1) Fc.
"""

from __future__ import annotations

import math

import numpy as np

from .lpv_controller import expm
from .model import QuarterCarParameters, project

H_REF = 1e-3  # [s] sampling period at which r_zdef, r_zdef_dot are standard deviations
TUNING = ("alpha0", "gamma", "q_alpha", "q_road", "r_zdef", "r_zdef_dot", "p_state0",
          "z_gate", "t_hold", "q_road_gate")


class FafeEstimator:
    """Adaptive (Kalman) estimator of the state and of the damper efficiency alpha."""

    def __init__(self, design: dict, p: QuarterCarParameters, **tuning: float):
        problems = p.problems()
        if problems:
            raise ValueError("; ".join(problems))
        unknown = sorted(set(tuning) - set(TUNING))
        if unknown:
            raise ValueError(f"unknown tuning parameter(s) {unknown}; allowed: {list(TUNING)}")
        t = {k: float(design["tuning"][k]) for k in TUNING}
        t.update({k: float(v) for k, v in tuning.items()})
        for k, v in t.items():
            if k == "alpha0":
                if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                    raise ValueError(f"alpha0 = {v!r} is not allowed: must be in [0, 1]")
            elif k == "t_hold":
                if not (math.isfinite(v) and v >= 0.0):
                    raise ValueError(f"t_hold = {v!r} is not allowed: must be finite and >= 0")
            elif not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{k} = {v!r} is not allowed: must be finite and > 0")
        self.tuning = t
        self.p = p
        ms, mus, ks, kt = p.ms, p.mus, p.ks, p.kt
        self.A0 = np.array([
            [0.0, 1.0, 0.0, 0.0],
            [-ks * (1.0 / ms + 1.0 / mus), 0.0, kt / mus, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [ks / mus, 0.0, -kt / mus, 0.0],
        ])
        self.bF = np.array([0.0, -(1.0 / ms + 1.0 / mus), 0.0, 1.0 / mus])
        self.br = np.array([0.0, 0.0, -1.0, 0.0])
        self.R = np.diag([t["r_zdef"] ** 2, t["r_zdef_dot"] ** 2])
        s0 = [0.0, 0.0, 0.0, 0.0, t["alpha0"]]
        P0 = np.diag([t["p_state0"] ** 2] * 4 + [t["gamma"]]).tolist()
        # the output filter (alpha update gated) and the detector (never gated)
        self.s, self.P = list(s0), [list(r) for r in P0]
        self.sd, self.Pd = list(s0), [list(r) for r in P0]
        self.hold = 0.0  # [s] remaining time during which the alpha update is frozen
        self._cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _discrete(self, h: float, q_road: float):
        key = (h, q_road)
        hit = self._cache.get(key)
        if hit is None:
            n = 4
            # Van Loan: Ad, bFd (ZOH of Fc) and the road-rate process noise Qd
            M = np.zeros((2 * n + 1, 2 * n + 1))
            M[:n, :n] = -self.A0
            M[:n, n:2 * n] = q_road * np.outer(self.br, self.br)
            M[n:2 * n, n:2 * n] = self.A0.T
            E = expm(M * h)
            Ad = E[n:2 * n, n:2 * n].T
            Qs = Ad @ E[:n, n:2 * n]
            Qs = 0.5 * (Qs + Qs.T)
            Z = np.zeros((n + 1, n + 1))
            Z[:n, :n], Z[:n, n] = self.A0, self.bF
            bFd = expm(Z * h)[:n, n]
            Q = np.zeros((5, 5))
            Q[:4, :4] = Qs
            Q[4, 4] = self.tuning["q_alpha"] * h
            hit = (Ad, bFd, Q)
            if len(self._cache) > 16:
                self._cache.clear()
            self._cache[key] = hit
        return hit

    def healthy_force(self, zdef_dot: float, F_req: float) -> float:
        """Fc = proj_D(F_req) at zdef_dot: what a healthy damper would deliver."""
        return project(F_req, zdef_dot, self.p)

    def outputs(self, zdef: float, zdef_dot: float, F_req: float):
        """(f_hat, alpha_hat, zs_hat, zs_dot_hat, zus_hat, zus_dot_hat); no state change.

        Absolute positions assume a flat road (zr = 0), exact outside the bump."""
        zd, zdd, zt, vus, a = self.s
        a = min(max(a, 0.0), 1.0)
        Fc = self.healthy_force(zdef_dot, F_req)
        return (a - 1.0) * Fc, a, zd + zt, zdd + vus, zt, vus

    @property
    def frozen(self) -> bool:
        """True while the alpha update of the output filter is frozen (unknown input)."""
        return self.hold > 0.0

    def _kf(self, s, P, e, R, alpha_gain: float, h: float, Fc: float, q_road: float):
        S = P[:2, :2] + R
        K = P[:, :2] @ np.linalg.inv(S)
        K[4, :] *= alpha_gain  # alpha update weighted (0: frozen); the state part is corrected
        s = s + K @ e
        IKC = np.eye(5)
        IKC[:, :2] -= K
        P = IKC @ P @ IKC.T + K @ R @ K.T  # Joseph form (valid for any gain)
        s[4] = min(max(s[4], 0.0), 1.0)  # projection onto [0, 1]
        Ad, bFd, Q = self._discrete(h, q_road)
        Phi = np.eye(5)
        Phi[:4, :4] = Ad
        Phi[:4, 4] = bFd * Fc
        s = Phi @ s
        P = Phi @ P @ Phi.T + Q
        P = 0.5 * (P + P.T)
        P[4, 4] = min(P[4, 4], self.tuning["gamma"])  # bounded forgetting
        return s, P

    def step(self, h: float, zdef: float, zdef_dot: float, F_req: float) -> None:
        """Correct with y(t) = (zdef, zdef_dot), then predict to t + h with Fc held."""
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"h = {h!r} is not allowed: must be finite and > 0")
        for name, v in (("zdef", zdef), ("zdef_dot", zdef_dot), ("F_req", F_req)):
            if not math.isfinite(v):
                raise ValueError(f"{name} = {v!r} is not allowed: must be finite")
        t = self.tuning
        h = float(h)
        Fc = self.healthy_force(zdef_dot, F_req)
        # Per-sample noise scaled with the sampling rate (R_d = R_c / h, R_c = R * H_REF):
        # the discrete filter is then a consistent discretisation of one continuous-time
        # filter, and its behaviour converges as the communication step shrinks.
        R = self.R * (H_REF / h)
        # detector: flat road, alpha free; its output error (in units of the measurement
        # noise at H_REF, a step-independent continuous-time signal) flags the unknown input
        sd, Pd = np.array(self.sd), np.array(self.Pd)
        ed = np.array([zdef - sd[0], zdef_dot - sd[1]])
        z = float((ed[0] / t["r_zdef"]) ** 2 + (ed[1] / t["r_zdef_dot"]) ** 2)
        if z > t["z_gate"]:
            self.hold = t["t_hold"] + h
        gated = self.hold > 0.0
        w = 0.0 if gated else 1.0
        sd, Pd = self._kf(sd, Pd, ed, R, 1.0, h, Fc, t["q_road"])
        # output filter: alpha frozen and the road modelled while the unknown input dominates
        s, P = np.array(self.s), np.array(self.P)
        e = np.array([zdef - s[0], zdef_dot - s[1]])
        s, P = self._kf(s, P, e, R, w, h, Fc, t["q_road_gate"] if gated else t["q_road"])
        self.hold = max(self.hold - h, 0.0)
        self.s, self.P = [float(v) for v in s], P.tolist()
        self.sd, self.Pd = [float(v) for v in sd], Pd.tolist()

    def get_state(self) -> dict:
        return {"s": list(self.s), "P": [list(r) for r in self.P],
                "s_det": list(self.sd), "P_det": [list(r) for r in self.Pd],
                "hold": float(self.hold)}

    def set_state(self, d: dict) -> None:
        out = []
        for ks, kp in (("s", "P"), ("s_det", "P_det")):
            s = [float(v) for v in d[ks]]
            P = [[float(v) for v in r] for r in d[kp]]
            if len(s) != 5 or len(P) != 5 or any(len(r) != 5 for r in P):
                raise ValueError(f"estimator state must have {ks} (5) and {kp} (5x5)")
            out.append((s, P))
        hold = float(d["hold"])
        if not (math.isfinite(hold) and hold >= 0.0):
            raise ValueError(f"hold = {hold!r} is not allowed: must be finite and >= 0")
        (self.s, self.P), (self.sd, self.Pd) = out
        self.hold = hold
