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
"""

from __future__ import annotations

import math

from .model import TABLE1, QuarterCarParameters, delivered_force

DEFAULT_MAX_SUBSTEP = 2.0e-4  # [s]; the wheel-hop mode is ~12 Hz, RK4 error << 1e-6 m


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
        """Advance the state by one communication step ``h`` (RK4 sub-steps).

        :meth:`derivative` written out inline (the damper force of
        :func:`~fmus.core.model.delivered_force` included), with the same floating-point
        operations in the same order: bit-identical to calling it, without the per-stage
        function calls and tuples."""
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
