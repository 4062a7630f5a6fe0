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

The step is RK4 over :meth:`QuarterCar.derivative` (:meth:`QuarterCar.step_reference`, the
readable Python reference) or the same arithmetic compiled (``plant_rk4`` of
fmus/core/_kernels.c, bit-identical: tests/cores/test_kernels.py).
"""

from __future__ import annotations

import math

from . import native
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
        self._k = native.KERNELS  # compiled plant_rk4 (fmus/core/native.py), or None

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
        """Advance the state by one communication step ``h``: :meth:`step_reference`,
        compiled (``plant_rk4``, the same operations in the same order) when the kernels
        are loaded."""
        k = self._k
        if k is None:
            self.step_reference(h, zr, zr_dot, F_req, alpha)
            return
        p = self.p
        zs, vs, zus, vus = self.x
        self.x = k.plant_rk4(zs, vs, zus, vus, h, self.max_substep, p.ms, p.mus, p.ks, p.kt,
                             p.c_min, p.c_max, zr, zr_dot, F_req, alpha)
        self.road_age = h

    def step_reference(self, h: float, zr: float, zr_dot: float, F_req: float,
                       alpha: float) -> None:
        """Classic RK4 of eq. (1) over n = ceil(h / max_substep) equal sub-steps, the road
        zr + zr_dot (t - t_k), F_req and alpha held; the damper force re-projected at every
        stage (:meth:`derivative`)."""
        n = max(1, math.ceil(h / self.max_substep - 1e-9))
        dt = h / n
        x = self.x
        for i in range(n):
            t0 = i * dt
            r0, r1, r2 = zr + zr_dot * t0, zr + zr_dot * (t0 + 0.5 * dt), zr + zr_dot * (t0 + dt)
            k1 = self.derivative(x, r0, F_req, alpha)
            k2 = self.derivative(_moved(x, 0.5 * dt, k1), r1, F_req, alpha)
            k3 = self.derivative(_moved(x, 0.5 * dt, k2), r1, F_req, alpha)
            k4 = self.derivative(_moved(x, dt, k3), r2, F_req, alpha)
            x = tuple(xi + dt / 6.0 * (a + 2.0 * b + 2.0 * c + d)
                      for xi, a, b, c, d in zip(x, k1, k2, k3, k4))
        self.x = x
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


def _moved(x: tuple[float, ...], dt: float, k: tuple[float, ...]) -> tuple[float, ...]:
    """x + dt k, the state of an RK4 stage."""
    return tuple(xi + dt * ki for xi, ki in zip(x, k))
