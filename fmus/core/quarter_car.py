"""Quarter-car plant with a semi-active, possibly leaking damper (eq. 1-3).

The damper force is re-evaluated at every internal sub-step: it is the projection of the
held request F_req onto the dissipative domain D(zdef_dot) at the *current* deflection
speed, times the efficiency alpha (eq. 3, Fig. 2-3). The plant therefore stays physical
(semi-active) and accurate whatever communication step the master takes.

Integration: classic RK4 on sub-steps no longer than ``max_substep``. Over one
communication step the road is reconstructed as zr(t) = zr + zr_dot (t - t_k) (a
first-order hold when the road rate is known, a zero-order hold when zr_dot = 0);
F_req and alpha are held.

Between a step and the next setting of the road input, the plant's road is its own
extrapolation zr + zr_dot (t - t_k) (``road_age`` = t - t_k, reset to 0 when a new road
value arrives): what a sensor reads in that interval (the tyre force, the wheel
acceleration) is the physical value at the end of the step, not the one of the stale input.

Speed (exact to rounding): the damper force is alpha times one of three linear expressions,
the request (inside D) or c_min or c_max times the deflection rate (at an edge of D). While
every RK4 stage of a step falls in the same one, the whole step (all sub-steps) is an
affine map of (state, zr, zr_dot, alpha F_req): it is built once per (step, sub-steps,
expression, alpha) by running the same RK4 on unit vectors, and used when a bound of the
stage deflection rates (from the same map) keeps every stage in that expression's interval;
otherwise the RK4 stages are computed one by one. The two agree to rounding
(tests/test_algorithms.py: within 1e-12 of the state's scale).
"""

from __future__ import annotations

import math

from . import native
from .model import TABLE1, QuarterCarParameters, delivered_force

DEFAULT_MAX_SUBSTEP = 2.0e-4  # [s]; the wheel-hop mode is ~12 Hz, RK4 error << 1e-6 m
# the expressions of the damper force: the request, the c_min edge, the c_max edge of D
_REQUEST, _EDGE_MIN, _EDGE_MAX = 0, 1, 2
_UNSEEN = object()


class QuarterCar:
    """State (zs, zs_dot, zus, zus_dot) and its integration over communication steps."""

    def __init__(self, p: QuarterCarParameters = TABLE1,
                 max_substep: float = DEFAULT_MAX_SUBSTEP,
                 x0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)):
        problems = p.problems()
        if not (math.isfinite(max_substep) and max_substep > 0.0):
            problems.append(f"max_substep = {max_substep!r} is not allowed: must be > 0")
        if problems:
            raise ValueError("; ".join(problems))
        self.p = p
        self.max_substep = float(max_substep)
        self.x = tuple(float(v) for v in x0)
        self.road_age = 0.0  # [s] age of the held road input (see the module docstring)
        self._maps: dict[tuple, tuple | None] = {}  # affine step maps (module docstring)
        self._seen: dict[tuple, int] = {}
        self._key: tuple | None = None  # the last map used, and itself
        self._map: tuple | None = None
        self._k = native.KERNELS  # compiled step_stages (fmus/core/native.py), or None

    # -- physics --------------------------------------------------------------------
    def damper_force(self, zdef_dot: float, F_req: float, alpha: float) -> float:
        """alpha * proj_D(zdef_dot)(F_req): the force the damper delivers (eq. 3, 12)."""
        return delivered_force(F_req, zdef_dot, alpha, self.p)

    def derivative(self, x, zr: float, F_req: float, alpha: float):
        """Right-hand side of eq. (1) with F_sa from :meth:`damper_force`."""
        zs, vs, zus, vus = x
        p = self.p
        F_spring = p.ks * (zs - zus)
        F_sa = self.damper_force(vs - vus, F_req, alpha)
        F_tire = p.kt * (zus - zr)
        return (
            vs,
            (-F_spring - F_sa) / p.ms,
            vus,
            (F_spring + F_sa - F_tire) / p.mus,
        )

    def road_now(self, zr: float, zr_dot: float) -> float:
        """The road height now: the held input extrapolated over its age."""
        return zr + zr_dot * self.road_age if self.road_age else zr

    def accelerations(self, zr: float, F_req: float, alpha: float) -> tuple[float, float]:
        """(zs_ddot, zus_ddot) at the current state with the given inputs."""
        d = self.derivative(self.x, zr, F_req, alpha)
        return d[1], d[3]

    # -- integration ----------------------------------------------------------------
    def step(self, h: float, zr: float, zr_dot: float, F_req: float, alpha: float) -> None:
        """Advance the state by one communication step ``h`` (RK4 sub-steps): by the step's
        affine map when every stage stays in one expression of the damper force, else
        stage by stage (:meth:`step_stages`); the two agree to rounding."""
        if self._k is not None:
            self.step_stages(h, zr, zr_dot, F_req, alpha)
            return
        if not (math.isfinite(F_req) and math.isfinite(alpha)):
            self.step_stages(h, zr, zr_dot, F_req, alpha)
            return
        zs, vs, zus, vus = self.x
        v = vs - vus
        p = self.p
        # the expression of the damper force at v, and the interval of v it holds on
        c_min, c_max = p.c_min, p.c_max
        inf = math.inf
        if F_req == 0.0 or c_max == 0.0:
            kind, lo, hi = _EDGE_MIN, -inf, inf
        else:
            a = F_req / c_max
            b = F_req / c_min if c_min > 0.0 else math.copysign(inf, F_req)
            if F_req > 0.0:
                kind, lo, hi = ((_EDGE_MIN, -inf, 0.0) if v <= 0.0 else
                                (_EDGE_MAX, 0.0, a) if v <= a else
                                (_REQUEST, a, b) if v <= b else (_EDGE_MIN, b, inf))
            else:
                kind, lo, hi = ((_EDGE_MIN, 0.0, inf) if v >= 0.0 else
                                (_EDGE_MAX, a, 0.0) if v >= a else
                                (_REQUEST, b, a) if v >= b else (_EDGE_MIN, -inf, b))
        key = (h, kind, None if kind == _REQUEST else alpha)
        if key == self._key:
            m = self._map
        else:
            m = self._maps.get(key, _UNSEEN)
            if m is _UNSEEN:  # built at its second use (a ramp of alpha never repeats one)
                m = None
                seen = self._seen.get(key, 0) + 1
                if seen >= 2:
                    m = self._build(h, kind, alpha)
                    if len(self._maps) >= 32:
                        self._maps.clear()
                    self._maps[key] = m
                else:
                    if len(self._seen) >= 256:
                        self._seen.clear()
                    self._seen[key] = seen
            if m is not None:
                self._key, self._map = key, m
        if m is not None:
            Fa = alpha * F_req if kind == _REQUEST else 0.0
            bound, rows = m
            b0, b1, b2, b3, b4, b5, b6 = bound
            beta = (b0 * abs(zs - zus) + b1 * abs(v) + b2 * abs(zus - zr) + b3 * abs(vus)
                    + b4 * abs(zr) + b5 * abs(zr_dot) + b6 * abs(Fa))
            slack = 1.000001 * beta + 1e-12 * (abs(v) + beta)
            if lo + slack <= v <= hi - slack:
                self.x = tuple(r0 * zs + r1 * vs + r2 * zus + r3 * vus + r4 * zr
                               + r5 * zr_dot + r6 * Fa for r0, r1, r2, r3, r4, r5, r6 in rows)
                self.road_age = h
                return
        self.step_stages(h, zr, zr_dot, F_req, alpha)

    def _build(self, h: float, kind: int, alpha: float) -> tuple:
        """The affine map of one step in one damper expression: (bound, rows); rows[i] the
        coefficients of the new state i on (zs, vs, zus, vus, zr, zr_dot, alpha F_req),
        bound[k] the largest |coefficient of (stage rate - initial rate)| on the k-th of
        (zdef, zdef_dot, zus - zr, zus_dot, zr, zr_dot, alpha F_req)."""
        cols, rates = [], []
        for k in range(7):
            z = [0.0] * 7
            z[k] = 1.0
            x, r = self._stages_linear(h, z, kind, alpha)
            cols.append(x)
            rates.append([v - r[0] for v in r])  # stage rate - initial rate, per input k
        rows = tuple(tuple(cols[k][i] for k in range(7)) for i in range(4))
        # the bound in the coordinates (zdef, zdef_dot, zus - zr, zus_dot, zr, zr_dot,
        # alpha F_req), in which the rate depends on few of them (a tight bound):
        # z = (w0 + w2 + w4, w1 + w3, w2 + w4, w3, w4, w5, w6)
        d0, d1, d2, d3, d4, d5, d6 = rates
        bound = tuple(max(abs(v) for v in e) for e in (
            d0, d1, [a + b for a, b in zip(d0, d2)], [a + b for a, b in zip(d1, d3)],
            [a + b + c for a, b, c in zip(d0, d2, d4)], d5, d6))
        return bound, rows

    def _stages_linear(self, h: float, z: list[float], kind: int, alpha: float):
        """The RK4 of :meth:`step_stages` with the damper force in one expression (linear
        in z = (state, zr, zr_dot, alpha F_req)): the new state and the stage rates."""
        n = max(1, math.ceil(h / self.max_substep - 1e-9))
        dt = h / n
        p = self.p
        ms, mus, ks, kt = p.ms, p.mus, p.ks, p.kt
        c = alpha * (p.c_min if kind == _EDGE_MIN else p.c_max)
        zs, vs, zus, vus, zr, zr_dot, Fa = z
        rates = []

        def f(y0, y1, y2, y3, r):
            v = y1 - y3
            rates.append(v)
            F_sa = Fa if kind == _REQUEST else c * v
            F_spring = ks * (y0 - y2)
            return y1, (-F_spring - F_sa) / ms, y3, (F_spring + F_sa - kt * (y2 - r)) / mus

        for i in range(n):
            t0 = i * dt
            r0, r1, r2 = zr + zr_dot * t0, zr + zr_dot * (t0 + 0.5 * dt), zr + zr_dot * (t0 + dt)
            k1 = f(zs, vs, zus, vus, r0)
            k2 = f(zs + 0.5 * dt * k1[0], vs + 0.5 * dt * k1[1], zus + 0.5 * dt * k1[2],
                   vus + 0.5 * dt * k1[3], r1)
            k3 = f(zs + 0.5 * dt * k2[0], vs + 0.5 * dt * k2[1], zus + 0.5 * dt * k2[2],
                   vus + 0.5 * dt * k2[3], r1)
            k4 = f(zs + dt * k3[0], vs + dt * k3[1], zus + dt * k3[2], vus + dt * k3[3], r2)
            zs, vs, zus, vus = (x + dt / 6.0 * (a + 2.0 * b + 2.0 * c_ + d) for x, a, b, c_, d
                                in zip((zs, vs, zus, vus), k1, k2, k3, k4))
        return (zs, vs, zus, vus), rates

    def step_stages(self, h: float, zr: float, zr_dot: float, F_req: float,
                    alpha: float) -> None:
        """Advance the state by one communication step ``h``, RK4 stage by stage.

        :meth:`derivative` written out inline (the damper force of
        :func:`~fmus.core.model.delivered_force` included), with the same floating-point
        operations in the same order: bit-identical to calling it, without the per-stage
        function calls and tuples; the compiled kernel when there is one (the same code
        in C, bit-identical)."""
        k = self._k
        if k is not None:
            p = self.p
            zs, vs, zus, vus = self.x
            self.x = k.plant_rk4(zs, vs, zus, vus, h, self.max_substep, p.ms, p.mus, p.ks,
                                 p.kt, p.c_min, p.c_max, zr, zr_dot, F_req, alpha)
            self.road_age = h
            return
        n = max(1, math.ceil(h / self.max_substep - 1e-9))
        dt = h / n
        p = self.p
        ms, mus, ks, kt, c_min, c_max = p.ms, p.mus, p.ks, p.kt, p.c_min, p.c_max
        half = 0.5 * dt
        sixth = dt / 6.0
        zs, vs, zus, vus = self.x
        for i in range(n):
            t0 = i * dt
            r0 = zr + zr_dot * t0
            r1 = zr + zr_dot * (t0 + 0.5 * dt)
            r2 = zr + zr_dot * (t0 + dt)
            # k1 at x
            v = vs - vus
            lo, hi = c_min * v, c_max * v
            if lo > hi:
                lo, hi = hi, lo
            F_sa = alpha * (lo if F_req < lo else hi if F_req > hi else F_req)
            F_spring = ks * (zs - zus)
            a1, b1, c1 = vs, (-F_spring - F_sa) / ms, vus
            d1 = (F_spring + F_sa - kt * (zus - r0)) / mus
            # k2 at x + dt/2 k1
            y0, y1, y2, y3 = zs + half * a1, vs + half * b1, zus + half * c1, vus + half * d1
            v = y1 - y3
            lo, hi = c_min * v, c_max * v
            if lo > hi:
                lo, hi = hi, lo
            F_sa = alpha * (lo if F_req < lo else hi if F_req > hi else F_req)
            F_spring = ks * (y0 - y2)
            a2, b2, c2 = y1, (-F_spring - F_sa) / ms, y3
            d2 = (F_spring + F_sa - kt * (y2 - r1)) / mus
            # k3 at x + dt/2 k2
            y0, y1, y2, y3 = zs + half * a2, vs + half * b2, zus + half * c2, vus + half * d2
            v = y1 - y3
            lo, hi = c_min * v, c_max * v
            if lo > hi:
                lo, hi = hi, lo
            F_sa = alpha * (lo if F_req < lo else hi if F_req > hi else F_req)
            F_spring = ks * (y0 - y2)
            a3, b3, c3 = y1, (-F_spring - F_sa) / ms, y3
            d3 = (F_spring + F_sa - kt * (y2 - r1)) / mus
            # k4 at x + dt k3
            y0, y1, y2, y3 = zs + dt * a3, vs + dt * b3, zus + dt * c3, vus + dt * d3
            v = y1 - y3
            lo, hi = c_min * v, c_max * v
            if lo > hi:
                lo, hi = hi, lo
            F_sa = alpha * (lo if F_req < lo else hi if F_req > hi else F_req)
            F_spring = ks * (y0 - y2)
            a4, b4, c4 = y1, (-F_spring - F_sa) / ms, y3
            d4 = (F_spring + F_sa - kt * (y2 - r2)) / mus
            zs = zs + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            vs = vs + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            zus = zus + sixth * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
            vus = vus + sixth * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
        self.x = (zs, vs, zus, vus)
        self.road_age = h

    def get_state(self) -> dict:
        return {"x": list(self.x), "road_age": self.road_age}

    def set_state(self, d: dict) -> None:
        x = tuple(float(v) for v in d["x"])
        if len(x) != 4:
            raise ValueError(f"plant state must have 4 entries, got {len(x)}")
        age = float(d.get("road_age", 0.0))
        if not (math.isfinite(age) and age >= 0.0):
            raise ValueError(f"plant state road_age = {age!r} must be finite and >= 0")
        self.x = x
        self.road_age = age
