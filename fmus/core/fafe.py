"""Fault (damper efficiency) estimator: the adaptive observer actually used (section 3).

Pure numerical core (stdlib + numpy). ``design``: the artifact's observer
(:class:`~.design.ObserverDesign`).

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

Implementation (speed, exact to rounding): each filter's prior is one row z = [s, vech(P)]
(35 numbers) of a 3 x 35 array (detector, output filter, road filter). The correction and
the prediction are folded into the Riccati difference equation

    s' = Phi s + W S^-1 e,   P' = Phi P Phi' - W S^-1 W' + Q,   W = Phi P C',  S = C P C' + R,

whose parts linear in z (Phi s, vech(Phi P Phi') + vech(Q), W) are one matrix product
with an operator built once per (h, model): Phi = Phi0 + Fc bFd e_alpha' is affine in the
held healthy force Fc, so they are quadratic polynomials in Fc, [z, Fc z, Fc^2 z, 1] @ L.
What remains per step is the 2 x 2 inverse (scalars) and the rank-2 term W S^-1 W'. In
exact arithmetic this is the filter of (9)-(10) above (Joseph form correction, then
prediction); in floating point it differs by rounding (tests/master/test_algorithms.py: within
1e-9 relative on the states and covariances over 400 mixed steps, and the bump runs of
`semiactive-ftc run bump` within 1e-9 of the Joseph-form filters).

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

from . import native
from .design import ObserverDesign
from .lpv_controller import expm
from .model import QuarterCarParameters, project, resolve_tuning

H_REF = 1e-3  # [s] sampling period at which r_zdef, r_zdef_dot are standard deviations
ROAD_LEAK = 50.0  # [1/s] decay of the road-rate states v, a in the flat-road model
N = 7  # [zdef, zdef_dot, zt, zus_dot, v, a, alpha]
TUNING = ("alpha0", "gamma", "q_alpha", "q_road", "r_zdef", "r_zdef_dot", "p_state0",
          "z_gate", "t_hold", "q_jerk")
_FILTERS = (("s", "P"), ("s_det", "P_det"), ("s_road", "P_road"))
_ROWS = (1, 0, 2)  # their rows in the filters' array: detector, output, road
_IU = np.triu_indices(N)  # vech: the upper triangle, row by row (28 entries)
_NZ = N + len(_IU[0])  # one filter: s and vech(P) (35 numbers)
_NX = 3 * _NZ + 3  # the operator's input [z, Fc z, Fc^2 z, 1, y0, y1]
_NY = _NZ + 2 * (N + 1)  # its output [z' before the rank-2 term, -e0, W0, -e1, W1]
_POS = {(int(i), int(j)): N + k for k, (i, j) in enumerate(zip(*_IU))}
# A filter's row z: s, then vech(P) reordered so that what each step reads as scalars
# comes first (P00, P01, P11, P0a, P1a, Paa), then the rest of vech(P) in its order.
_READ = [_POS[(0, 0)], _POS[(0, 1)], _POS[(1, 1)], _POS[(0, N - 1)], _POS[(1, N - 1)],
         _POS[(N - 1, N - 1)]]
_ORDER = np.array(list(range(N)) + _READ + [k for k in range(N, _NZ) if k not in _READ])
_NREAD = N + len(_READ)  # s, P00, P01, P11, P0a, P1a, Paa
_IAA = N + len(_READ) - 1  # P_alpha,alpha in a row
# The operator's output per filter: z' before the rank-2 term, then [-e0, W[:, 0], -e1,
# W[:, 1]] (the 2 x (N + 1) matrix [-e, W']) and W row by row (N x 2).
_NY = _NZ + 2 * (N + 1) + 2 * N
_EW = slice(_NZ, _NZ + 2 * (N + 1))
_W = slice(_NZ + 2 * (N + 1), _NY)
_NX = 3 * _NZ + 3  # its input [z, Fc z, Fc^2 z, 1, y0, y1]
# gather from (W S^-1) [-e, W'] (N x (N + 1), flattened): s_i -> (i, 0), P_ij -> (i, 1 + j)
_PAIR = {v: k for k, v in _POS.items()}
_GATHER = np.array([m * (N + 1) if m < N else _PAIR[m][0] * (N + 1) + 1 + _PAIR[m][1]
                    for m in _ORDER])
_E_ALPHA = np.eye(N)[N - 1]

class FafeEstimator:
    """Adaptive (Kalman) estimator of the state and of the damper efficiency alpha."""

    def __init__(self, design: ObserverDesign, p: QuarterCarParameters, **tuning: float):
        problems = p.problems()
        if problems:
            raise ValueError("; ".join(problems))
        t = resolve_tuning(design.tuning, tuning, TUNING, nonnegative=("t_hold",))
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
        s0 = [0.0] * (N - 1) + [t["alpha0"]]
        P0 = np.diag([t["p_state0"] ** 2] * (N - 1) + [t["gamma"]])
        # rows: detector (flat road, alpha free), output filter, road filter (smooth road)
        self._Z = np.tile(np.concatenate([s0, P0[_IU]])[_ORDER], (3, 1))
        self._Zx = np.empty((3, _NX))  # scratch: [z, Fc z, Fc^2 z, 1, y0, y1]
        self._Zx[:, 3 * _NZ] = 1.0
        self._Y = np.empty((3, _NY))  # scratch: the operator's output
        # views and scratch of the step, made once (no array is allocated per step): the
        # filters' rows Z are updated in place
        Zx, Y = self._Zx, self._Y
        self._Zx_poly = Zx[:, :3 * _NZ].reshape(3, 3, _NZ)
        self._Zx_y = Zx[:, 3 * _NZ + 1:]
        self._Z_poly = self._Z[:, None, :]
        self._fc = np.ones((3, 1))  # (1, Fc, Fc^2)
        self._Y_W = Y[:, _W].reshape(3, N, 2)
        self._Y_EW = Y[:, _EW].reshape(3, 2, N + 1)
        self._Y_z = Y[:, :_NZ]
        self._sinv = np.empty((3, 2, 2))
        self._sinv_flat = self._sinv.reshape(12)
        self._M = np.empty((3, N, 2))
        self._R2 = np.empty((3, N, N + 1))
        self._R2_flat = self._R2.reshape(3, N * (N + 1))
        self._R2_gathered = np.empty((3, _NZ))
        self.s = list(s0)  # the output filter's state (a list of floats)
        self.hold = 0.0  # [s] remaining time of the unknown-input flag
        self._cache: dict[tuple[float, bool | None], tuple] = {}
        self._ops: dict[float, tuple] = {}
        # measurement noise at H_REF (R_d = R H_REF / h per sample; synthesis/estimator_design
        # uses R for the continuous-time design check)
        self.R = np.diag([t["r_zdef"] ** 2, t["r_zdef_dot"] ** 2])
        self._r2 = (t["r_zdef"] ** 2, t["r_zdef_dot"] ** 2)
        self._gamma, self._z_gate, self._t_hold = t["gamma"], t["z_gate"], t["t_hold"]
        self._r = (t["r_zdef"], t["r_zdef_dot"])
        self._c_min, self._c_max = p.c_min, p.c_max
        self._h: float | None = None  # the last step and its operators
        # the compiled step (fmus/core/native.py): the three filters as full (s, P) rows
        self._k = native.KERNELS
        self._zf = np.tile(np.concatenate([s0, P0.ravel()]), (3, 1))
        self._models: dict[float, tuple] = {}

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

    def _operators(self, h: float):
        """Per step h: (L_flat, L_smooth, b_flat, b_smooth); L (108 x 65) takes a
        filter's [z, Fc z, Fc^2 z, 1, y0, y1] (z in the order _ORDER) to [z' before the
        rank-2 term (Phi s, vech(Phi P Phi' + Q)), -e0, W[:, 0], -e1, W[:, 1], W row by
        row], with e = y - s[:2] and W = Phi P[:, :2]; b = (bFd, 0)."""
        ops = self._ops.get(h)
        if ops is None:
            Ls, bs = [], []
            for smooth in (False, True):
                Phi0, bFd, Q = self._discrete(h, smooth)
                b = np.zeros(N)
                b[:N - 1] = bFd
                L = np.zeros((_NX, _NY))
                for col, m in enumerate(_ORDER):  # z's entry col is natural entry m
                    z = np.zeros(_NZ)
                    z[m] = 1.0
                    s, P = z[:N], np.zeros((N, N))
                    P[_IU] = z[N:]
                    P = P + np.triu(P, 1).T
                    c = Phi0 @ P[:, N - 1]
                    terms = (  # the coefficients of Fc^0, Fc^1, Fc^2: z', W
                        (Phi0 @ s, (Phi0 @ P @ Phi0.T)[_IU], Phi0 @ P[:, :2]),
                        (b * s[N - 1], (np.outer(b, c) + np.outer(c, b))[_IU],
                         np.outer(b, P[N - 1, :2])),
                        (np.zeros(N), (P[N - 1, N - 1] * np.outer(b, b))[_IU],
                         np.zeros((N, 2))))
                    for k, (ds, dP, dW) in enumerate(terms):
                        row = L[k * _NZ + col]
                        row[:_NZ] = np.concatenate([ds, dP])[_ORDER]
                        row[_NZ + 1:_NZ + 1 + N] = dW[:, 0]
                        row[_NZ + 2 + N:_EW.stop] = dW[:, 1]
                        row[_W] = dW.ravel()
                    if m in (0, 1):  # -e = s[:2] - y
                        L[col, _NZ + m * (N + 1)] = 1.0
                L[3 * _NZ, :_NZ] = np.concatenate([np.zeros(N), Q[_IU]])[_ORDER]
                L[3 * _NZ + 1, _NZ] = L[3 * _NZ + 2, _NZ + N + 1] = -1.0
                Ls.append(L)
                bs.append(np.concatenate([bFd, [0.0]]))
            if len(self._ops) > 16:  # a variable-step master: keep the cache bounded
                self._ops.clear()
            ops = self._ops[h] = (*Ls, *bs)
        return ops

    def step(self, h: float, zdef: float, zdef_dot: float, F_req: float) -> None:
        """Correct with y(t) = (zdef, zdef_dot), then predict to t + h with Fc held."""
        if not (h > 0.0 and math.isfinite(h) and math.isfinite(zdef)
                and math.isfinite(zdef_dot) and math.isfinite(F_req)):
            if not (math.isfinite(h) and h > 0.0):
                raise ValueError(f"h = {h!r} is not allowed: must be finite and > 0")
            for name, v in (("zdef", zdef), ("zdef_dot", zdef_dot), ("F_req", F_req)):
                if not math.isfinite(v):
                    raise ValueError(f"{name} = {v!r} is not allowed: must be finite")
        h = float(h)
        # Fc = proj_D(F_req) at zdef_dot (healthy_force, written out)
        lo, hi = self._c_min * zdef_dot, self._c_max * zdef_dot
        if lo > hi:
            lo, hi = hi, lo
        Fc = lo if F_req < lo else hi if F_req > hi else F_req
        if self._k is not None:
            self._step_native(h, zdef, zdef_dot, Fc)
            return
        if h == self._h:
            L_flat, L_smooth, b_flat, b_smooth, r0, r1 = self._ops_h
        else:
            # Per-sample noise scaled with the sampling rate (R_d = R_c / h, R_c = R H_REF):
            # the discrete filter is then a consistent discretisation of one continuous-
            # time filter, and its behaviour converges as the communication step shrinks.
            scale = H_REF / h
            self._ops_h = (*self._operators(h), self._r2[0] * scale, self._r2[1] * scale)
            self._h = h
            L_flat, L_smooth, b_flat, b_smooth, r0, r1 = self._ops_h
        Z = self._Z
        rows = Z[:, :_NREAD].tolist()  # s, P00, P01, P11, P0a, P1a, Paa
        det = rows[0]
        z = ((zdef - det[0]) / self._r[0]) ** 2 + ((zdef_dot - det[1]) / self._r[1]) ** 2
        if z > self._z_gate:
            self.hold = self._t_hold + h
        sinv, clips = [], []
        gamma = self._gamma
        for f, (s0, s1, _, _, _, _, sa, p00, p01, p11, p0a, p1a, paa) in enumerate(rows):
            if paa > gamma:  # P_alpha,alpha capped at gamma (bounded forgetting)
                Z[f, _IAA] = gamma
            a, d = p00 + r0, p11 + r1
            r = 1.0 / (a * d - p01 * p01)  # S = C P C' + R is 2 x 2: closed-form inverse
            i00, i01, i11 = d * r, -p01 * r, a * r
            sinv += (i00, i01, i01, i11)
            e0, e1 = zdef - s0, zdef_dot - s1
            alpha = sa + (p0a * i00 + p1a * i01) * e0 + (p0a * i01 + p1a * i11) * e1
            if not 0.0 <= alpha <= 1.0:  # the projection of alpha onto [0, 1]
                clips.append((f, min(max(alpha, 0.0), 1.0) - alpha))
        Zx, Y = self._Zx, self._Y
        fc = self._fc
        fc[1, 0] = Fc
        fc[2, 0] = Fc * Fc
        np.multiply(self._Z_poly, fc, out=self._Zx_poly)
        self._Zx_y[:] = (zdef, zdef_dot)
        np.matmul(Zx[:2], L_flat, out=Y[:2])
        np.matmul(Zx[2], L_smooth, out=Y[2])
        self._sinv_flat[:] = sinv
        M = np.matmul(self._Y_W, self._sinv, out=self._M)  # W S^-1
        # z' = Phi s + W S^-1 e, vech(Phi P Phi' + Q - W S^-1 W'), into Z
        np.matmul(M, self._Y_EW, out=self._R2)
        np.take(self._R2_flat, _GATHER, axis=1, out=self._R2_gathered)
        np.subtract(self._Y_z, self._R2_gathered, out=Z)
        for f, delta in clips:  # + delta Phi e_alpha = delta (Fc bFd, 1)
            Z[f, :N] += delta * Fc * (b_smooth if f == 2 else b_flat) + delta * _E_ALPHA
        if self.hold > 0.0:  # unknown road: the smooth-road filter's estimate
            Z[1] = Z[2]
        # (flat road: the exact model refines alpha from the free response)
        # Count the hold down; a remainder of rounding size is zero, so a host whose step
        # is off by an ulp (libcosim's integer-nanosecond clock) releases on the same step.
        self.hold = self.hold - h if self.hold - h > 1e-6 * h else 0.0
        self.s = Z[1, :N].tolist()

    def _step_native(self, h: float, zdef: float, zdef_dot: float, Fc: float) -> None:
        """:meth:`step` by ``fafe_step`` (_kernels.c): each filter's correction and
        prediction written out on the full (s, P), the same algebra as the operators."""
        m = self._models.get(h)
        if m is None:
            rows = []
            for smooth in (False, True):
                Phi0, bFd, Q = self._discrete(h, smooth)
                rows.append(np.concatenate([Phi0.ravel(), bFd, [0.0], Q.ravel()]))
            scale = H_REF / h
            if len(self._models) > 16:
                self._models.clear()
            m = self._models[h] = (np.array(rows), self._r2[0] * scale,
                                   self._r2[1] * scale)
        models, r0, r1 = m
        out = self._k.fafe_step(self._zf, models, zdef, zdef_dot, Fc, r0, r1, self._r[0],
                                self._r[1], self._gamma, self._z_gate, self._t_hold,
                                self.hold, h)
        self.hold = out[0]
        self.s = list(out[1:])

    def _filter(self, row: int) -> tuple[list[float], list[list[float]]]:
        if self._k is not None:
            zf = self._zf[row]
            P = zf[N:].reshape(N, N).copy()
            P[N - 1, N - 1] = min(P[N - 1, N - 1], self._gamma)  # capped (see step)
            return zf[:N].tolist(), P.tolist()
        z = np.empty(_NZ)
        z[_ORDER] = self._Z[row]
        z[_ORDER[_IAA]] = min(z[_ORDER[_IAA]], self._gamma)  # capped (see step)
        P = np.zeros((N, N))
        P[_IU] = z[N:]
        P = P + np.triu(P, 1).T
        return z[:N].tolist(), P.tolist()

    def get_state(self) -> dict:
        d: dict = {"hold": float(self.hold)}
        for (ks, kp), row in zip(_FILTERS, _ROWS):
            d[ks], d[kp] = self._filter(row)
        return d

    def set_state(self, d: dict) -> None:
        """Restore :meth:`get_state`'s data (of each covariance its upper triangle)."""
        Z = np.empty((3, _NZ))
        for (ks, kp), row in zip(_FILTERS, _ROWS):
            s = [float(v) for v in d[ks]]
            P = [[float(v) for v in r] for r in d[kp]]
            if len(s) != N or len(P) != N or any(len(r) != N for r in P):
                raise ValueError(f"estimator state must have {ks} ({N}) and {kp} ({N}x{N})")
            if not all(math.isfinite(v) for v in s) or \
                    not all(math.isfinite(v) for r in P for v in r):
                raise ValueError(f"estimator state {ks}/{kp} must be finite")
            Z[row] = np.concatenate([s, np.array(P)[_IU]])[_ORDER]
        hold = float(d["hold"])
        if not (math.isfinite(hold) and hold >= 0.0):
            raise ValueError(f"hold = {hold!r} is not allowed: must be finite and >= 0")
        self._Z[:] = Z  # in place: the step's views refer to it
        for (ks, kp), row in zip(_FILTERS, _ROWS):
            P = np.array(d[kp], dtype=float)
            P = np.triu(P) + np.triu(P, 1).T  # of each covariance its upper triangle
            self._zf[row] = np.concatenate([np.array(d[ks], dtype=float), P.ravel()])
        self.hold = hold
        self.s = Z[1, :N].tolist()
