"""Fault (damper efficiency) estimator: the adaptive observer actually used (section 3).

Pure numerical core (stdlib + numpy). ``design`` is ``artifact["observer"]``.

Why not Theorem 1 as written: with y = [zdef, zdef_dot] no Hurwitz unknown-input observer
decoupling the road exists and (8) cannot hold (synthesis/observer_theorem1.py). Kept idea:
an adaptive observer driven by y and the known commanded force, the fault written as
f = (alpha - 1) Fc with Fc = proj_D(F_req) the healthy-damper force, so the delivered force is
alpha Fc with Fc a *known regressor*; alpha is estimated directly, projected onto [0, 1], and
is well defined at Fc = 0 (no division).

Model (road-relative coordinates, observable from y): x = [zdef, zdef_dot, zt = zus - zr,
zus_dot, v = zr_dot, a = zr_ddot, alpha], x' = A x + bF alpha Fc + noise, alpha' = drift.
Each filter is the Kalman filter of this LTV system (known, time-varying input matrix
bF Fc(t)); the alpha row of its gain acts on e_zdef and on e_zdef_dot (~ d/dt e_zdef): the
proportional + integral shape of (9)-(10), with the learning rate set by the covariance.
Exponentially stable error dynamics under uniform complete observability (Fc persistently
exciting); at Fc = 0 the alpha error stays constant (alpha is invisible at rest).

Identifiability during the bump (deviation: smooth-road prior). With y = [zdef, zdef_dot],
for any alpha some road zr(t) explains y exactly; a wrong alpha by d needs the extra road
dzr = -(1/ms) (double integral of d Fc) - ((1 + mus/ms)/kt) d Fc, whose rate carries Fc's
wheel-hop (~12 Hz) content. A real bump is smooth and low-frequency, so the *road filter*
models the road rate as an integrated random walk (v' = a, a' = w, E[w w] = ``q_jerk``):
road-rate content at frequency f costs ~ f^4, a 2 Hz bump is cheap, the 12 Hz road a wrong
alpha would need is expensive, and alpha is identified *during* the bump. The price is a
small bias (the jumps of zr_ddot at the ends of a raised-cosine bump, and the body-mode
free response a smooth road can partly explain), so the flat-road structure is kept for
outside the bump, where it is exact:
- the *detector* (flat road, alpha free) flags the unknown input when its prior output error,
  normalised by the noise levels at H_REF, z = (e_zdef / r_zdef)^2 + (e_zdef_dot /
  r_zdef_dot)^2 (a step-independent continuous-time signal), exceeds ``z_gate``; the flag
  holds ``t_hold`` after the last detection;
- the *output filter* runs the flat-road model (v, a decay at ROAD_LEAK, white road rate
  ``q_road``) while the road is flat, and is replaced by the road filter's estimate and
  covariance while the flag is up. So: alpha from the smooth-road filter during the bump,
  refined by the exact flat-road model from the free response after it.
P_alpha is capped at ``gamma`` in every filter (bounded forgetting). The noise levels keep the
filter poles well below 1/h at the communication steps used (convergence with the step).

Step semantics: step(h, y, F_req) first corrects with the measurement y at t, then predicts
to t + h with Fc = proj_D(F_req, zdef_dot) held. outputs() returns the current (predicted)
estimate: alpha_hat and the states have no direct feedthrough; f_hat = (alpha_hat - 1) Fc.
(Splitting long steps into <= 1 ms sub-steps, correcting once and then only predicting or
correcting with the held y, was tried for the variable-step master and gave no fewer macro
steps at equal accuracy: what limits the step is that alpha_hat needs measurements at about
1 kHz while the car moves, benchmarks/README.md.)
"""

from __future__ import annotations

import math

import numpy as np

from .lpv_controller import expm
from .model import QuarterCarParameters, project

H_REF = 1e-3  # [s] sampling period at which r_zdef, r_zdef_dot are standard deviations
ROAD_LEAK = 50.0  # [1/s] decay of the road-rate states v, a in the flat-road model
N = 7  # [zdef, zdef_dot, zt, zus_dot, v, a, alpha]
TUNING = ("alpha0", "gamma", "q_alpha", "q_road", "r_zdef", "r_zdef_dot", "p_state0",
          "z_gate", "t_hold", "q_jerk")
_FILTERS = (("s", "P"), ("s_det", "P_det"), ("s_road", "P_road"))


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
        self.br = np.array([0.0, 0.0, -1.0, 0.0])  # zt' = zus_dot - zr_dot
        self.R = np.diag([t["r_zdef"] ** 2, t["r_zdef_dot"] ** 2])
        s0 = [0.0] * (N - 1) + [t["alpha0"]]
        P0 = np.diag([t["p_state0"] ** 2] * (N - 1) + [t["gamma"]]).tolist()
        # output filter, detector (flat road, alpha free), road filter (smooth road, alpha free)
        # s: list of floats, P: ndarray (never modified in place, so shared safely)
        self.s, self.P = list(s0), np.array(P0)
        self.sd, self.Pd = list(s0), np.array(P0)
        self.sr, self.Pr = list(s0), np.array(P0)
        self.hold = 0.0  # [s] remaining time of the unknown-input flag
        self._cache: dict[tuple[float, bool], tuple] = {}
        self._R: dict[float, np.ndarray] = {}
        self._eye = np.eye(N)
        self._eye3 = np.stack([self._eye] * 3)

    def _discrete(self, h: float, smooth: bool):
        """(Phi0, bFd, Qd) cached per (h, model): Phi0 the 7x7 transition with Ad and a zero
        alpha column (bFd Fc goes there), Qd the process noise (+ alpha drift)."""
        key = (h, smooth)
        hit = self._cache.get(key)
        if hit is None:
            n = N - 1
            A = np.zeros((n, n))
            A[:4, :4] = self.A0
            A[:4, 4] = self.br  # road rate v enters zt
            A[4, 5] = 1.0
            Qc = np.zeros((n, n))
            Qc[:4, :4] = self.tuning["q_road"] * np.outer(self.br, self.br)
            if smooth:
                Qc[5, 5] = self.tuning["q_jerk"]  # v' = a, a' = w: integrated random walk
            else:
                A[4, 4] = A[5, 5] = -ROAD_LEAK  # flat road: v, a decay to 0
            # Van Loan: Ad and the process noise Qd; ZOH of Fc for bFd
            M = np.zeros((2 * n, 2 * n))
            M[:n, :n] = -A
            M[:n, n:] = Qc
            M[n:, n:] = A.T
            E = expm(M * h)
            Ad = E[n:, n:].T
            Qs = Ad @ E[:n, n:]
            Z = np.zeros((n + 1, n + 1))
            Z[:n, :n] = A
            Z[:4, n] = self.bF
            bFd = expm(Z * h)[:n, n]
            Q = np.zeros((N, N))
            Q[:n, :n] = 0.5 * (Qs + Qs.T)
            Q[n, n] = self.tuning["q_alpha"] * h
            Phi = np.eye(N)
            Phi[:n, :n] = Ad
            hit = (Phi, bFd, Q)
            if len(self._cache) > 48:
                self._cache.clear()
            self._cache[key] = hit
        return hit

    def healthy_force(self, zdef_dot: float, F_req: float) -> float:
        """Fc = proj_D(F_req) at zdef_dot: what a healthy damper would deliver."""
        return project(F_req, zdef_dot, self.p)

    def outputs(self, zdef: float, zdef_dot: float, F_req: float):
        """(f_hat, alpha_hat, zs_hat, zs_dot_hat, zus_hat, zus_dot_hat); no state change.

        Absolute positions assume a flat road (zr = 0), exact outside the bump."""
        zd, zdd, zt, vus = self.s[:4]
        a = min(max(self.s[N - 1], 0.0), 1.0)
        Fc = self.healthy_force(zdef_dot, F_req)
        return (a - 1.0) * Fc, a, zd + zt, zdd + vus, zt, vus

    @property
    def frozen(self) -> bool:
        """True while the unknown road is flagged (alpha from the smooth-road filter)."""
        return self.hold > 0.0

    def _discrete3(self, h: float):
        """The three filters' (Phi0, bFd, Qd) stacked: detector (flat), road (smooth),
        output (flat)."""
        key = (h, None)
        hit = self._cache.get(key)
        if hit is None:
            flat, smooth = self._discrete(h, False), self._discrete(h, True)
            hit = tuple(np.stack([f, r, f]) for f, r in zip(flat, smooth))
            self._cache[key] = hit
        return hit

    def _kf3(self, S, PP, y, R, h: float, Fc: float):
        """One Kalman step of the three filters at once, stacked (detector, road, output):
        correct with y (R its noise covariance), then predict over h with Fc held. The same
        floating-point operations as running them one by one (bit-identical), one numpy
        call each for the three; the output filter's result is dropped while the road is
        flagged."""
        E = np.array(y) - S[:, :2]
        A = PP[:, :2, :2] + R
        a, b, c, d = A[:, 0, 0], A[:, 0, 1], A[:, 1, 0], A[:, 1, 1]
        r = 1.0 / (a * d - b * c)  # S = P[:2, :2] + R is 2x2: closed-form inverse
        Sinv = np.empty((3, 2, 2))
        Sinv[:, 0, 0], Sinv[:, 0, 1] = d * r, -b * r
        Sinv[:, 1, 0], Sinv[:, 1, 1] = -c * r, a * r
        K = PP[:, :, :2] @ Sinv
        S = S + (K @ E[:, :, None])[:, :, 0]
        IKC = self._eye3.copy()
        IKC[:, :, :2] -= K
        PP = IKC @ PP @ IKC.transpose(0, 2, 1) + K @ R @ K.transpose(0, 2, 1)  # Joseph form
        S[:, N - 1] = np.minimum(np.maximum(S[:, N - 1], 0.0), 1.0)  # projection onto [0, 1]
        Phi0, bFd, Q = self._discrete3(h)
        Phi = Phi0.copy()
        Phi[:, :N - 1, N - 1] = bFd * Fc
        S = (Phi @ S[:, :, None])[:, :, 0]
        PP = Phi @ PP @ Phi.transpose(0, 2, 1) + Q
        PP = 0.5 * (PP + PP.transpose(0, 2, 1))
        PP[:, N - 1, N - 1] = np.minimum(PP[:, N - 1, N - 1], self.tuning["gamma"])
        return S, PP

    def step(self, h: float, zdef: float, zdef_dot: float, F_req: float) -> None:
        """Correct with y(t) = (zdef, zdef_dot), then predict to t + h with Fc held."""
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"h = {h!r} is not allowed: must be finite and > 0")
        for name, v in (("zdef", zdef), ("zdef_dot", zdef_dot), ("F_req", F_req)):
            if not math.isfinite(v):
                raise ValueError(f"{name} = {v!r} is not allowed: must be finite")
        t = self.tuning
        h = float(h)
        y = (zdef, zdef_dot)
        Fc = self.healthy_force(zdef_dot, F_req)
        # Per-sample noise scaled with the sampling rate (R_d = R_c / h, R_c = R * H_REF):
        # the discrete filter is then a consistent discretisation of one continuous-time
        # filter, and its behaviour converges as the communication step shrinks.
        R = self._R.get(h)
        if R is None:
            if len(self._R) > 16:
                self._R.clear()
            R = self._R[h] = self.R * (H_REF / h)
        z = float(((zdef - self.sd[0]) / t["r_zdef"]) ** 2
                  + ((zdef_dot - self.sd[1]) / t["r_zdef_dot"]) ** 2)
        if z > t["z_gate"]:
            self.hold = t["t_hold"] + h
        # detector (flat road), road filter (smooth road), output filter (flat road) at once
        S, PP = self._kf3(np.array([self.sd, self.sr, self.s]),
                          np.stack([self.Pd, self.Pr, self.P]), y, R, h, Fc)
        if self.hold > 0.0:  # unknown road: the smooth-road filter's estimate
            s, P = S[1], PP[1]
        else:  # flat road: the exact model refines alpha from the free response
            s, P = S[2], PP[2]
        # Count the hold down; a remainder of rounding size is zero, so a host whose step
        # is off by an ulp (libcosim's integer-nanosecond clock) releases on the same step.
        self.hold = self.hold - h if self.hold - h > 1e-6 * h else 0.0
        self.s, self.P = s.tolist(), P
        self.sd, self.Pd = S[0].tolist(), PP[0]
        self.sr, self.Pr = S[1].tolist(), PP[1]

    def get_state(self) -> dict:
        d: dict = {"hold": float(self.hold)}
        for (ks, kp), (s, P) in zip(_FILTERS, ((self.s, self.P), (self.sd, self.Pd),
                                               (self.sr, self.Pr))):
            d[ks], d[kp] = list(s), np.asarray(P).tolist()
        return d

    def set_state(self, d: dict) -> None:
        out = []
        for ks, kp in _FILTERS:
            s = [float(v) for v in d[ks]]
            P = [[float(v) for v in r] for r in d[kp]]
            if len(s) != N or len(P) != N or any(len(r) != N for r in P):
                raise ValueError(f"estimator state must have {ks} ({N}) and {kp} ({N}x{N})")
            if not all(math.isfinite(v) for v in s) or \
                    not all(math.isfinite(v) for r in P for v in r):
                raise ValueError(f"estimator state {ks}/{kp} must be finite")
            out.append((s, P))
        hold = float(d["hold"])
        if not (math.isfinite(hold) and hold >= 0.0):
            raise ValueError(f"hold = {hold!r} is not allowed: must be finite and >= 0")
        (self.s, self.P), (self.sd, self.Pd), (self.sr, self.Pr) = (
            (s, np.array(P, dtype=float)) for s, P in out)
        self.hold = hold
