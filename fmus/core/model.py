"""The quarter-car model: the one source of truth for parameters and matrices.

Nguyen, Sename, Dugard (2015), section 2: dynamics (1), damper model (2), oil-leakage
fault (3), state-space form (4), Table 1 parameters, and the dissipative domain D of
Fig. 2-3 with the clipping (orthogonal projection) of eq. (12).

Plain Python and numpy only: this package is bundled into every FMU.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class QuarterCarParameters:
    """Table 1 (Renault Megane Coupe quarter car), SI units."""

    ms: float = 315.0  # sprung mass [kg]
    mus: float = 37.5  # unsprung mass [kg]
    ks: float = 29500.0  # suspension spring [N/m]
    kt: float = 210000.0  # tyre stiffness [N/m]
    c_min: float = 700.0  # softest damper coefficient [N.s/m]
    c_max: float = 5000.0  # hardest damper coefficient [N.s/m]

    @property
    def c0(self) -> float:
        """Nominal damping c0 = (c_min + c_max) / 2 of eq. (2) [N.s/m]."""
        return 0.5 * (self.c_min + self.c_max)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def problems(self) -> list[str]:
        """Human-readable violations of physical validity (empty if valid)."""
        out = []
        for name in ("ms", "mus", "ks", "kt"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                out.append(f"{name} = {value!r} is not allowed: must be finite and > 0")
        if not (np.isfinite(self.c_min) and self.c_min >= 0.0):
            out.append(f"c_min = {self.c_min!r} is not allowed: must be finite and >= 0")
        if not (np.isfinite(self.c_max) and self.c_max >= self.c_min):
            out.append(
                f"c_max = {self.c_max!r} is not allowed: must be finite and >= c_min "
                f"({self.c_min!r})"
            )
        return out


TABLE1 = QuarterCarParameters()

# State ordering of eq. (4): x = (zs, zs_dot, zus, zus_dot).
STATE_NAMES = ("zs", "zs_dot", "zus", "zus_dot")


@dataclass(frozen=True)
class StateSpace:
    """Matrices of eq. (4): x' = A x + B1 w + B2 u + E f, y = C x."""

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    E: np.ndarray
    C: np.ndarray


def state_space(p: QuarterCarParameters = TABLE1, c: float | None = None) -> StateSpace:
    """Eq. (4) with the damper linearised at coefficient ``c`` (default c0).

    With c = c0, u is the controller's force around the nominal damper (eq. 2) and f the
    fault force of eq. (3). Any other c gives the passive car with damper c (u = f = 0).
    """
    c = p.c0 if c is None else float(c)
    ms, mus, ks, kt = p.ms, p.mus, p.ks, p.kt
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-ks / ms, -c / ms, ks / ms, c / ms],
            [0.0, 0.0, 0.0, 1.0],
            [ks / mus, c / mus, -(ks + kt) / mus, -c / mus],
        ]
    )
    B1 = np.array([[0.0], [0.0], [0.0], [kt / mus]])
    B2 = np.array([[0.0], [-1.0 / ms], [0.0], [1.0 / mus]])
    E = B2.copy()
    C = np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1.0]])
    return StateSpace(A=A, B1=B1, B2=B2, E=E, C=C)


def domain(zdef_dot: float, p: QuarterCarParameters = TABLE1, alpha: float = 1.0):
    """Bounds (lower, upper) of the dissipative domain alpha * D(zdef_dot), Fig. 2-3.

    D(v) = [c_min v, c_max v] for v >= 0, mirrored for v < 0: the damper can only
    oppose the deflection speed, with a coefficient between c_min and c_max.
    """
    a = alpha * p.c_min * zdef_dot
    b = alpha * p.c_max * zdef_dot
    return (a, b) if a <= b else (b, a)


def project(F: float, zdef_dot: float, p: QuarterCarParameters = TABLE1, alpha: float = 1.0):
    """Orthogonal projection of the force ``F`` onto alpha * D(zdef_dot), eq. (12).

    The bounds of :func:`domain` written out (the same operations): this runs several
    times a step in the plant and the estimators."""
    a = alpha * p.c_min * zdef_dot
    b = alpha * p.c_max * zdef_dot
    lo, hi = (a, b) if a <= b else (b, a)
    return lo if F < lo else hi if F > hi else F


def delivered_force(F_req: float, zdef_dot: float, alpha: float,
                    p: QuarterCarParameters = TABLE1) -> float:
    """Force of a leaking damper, eq. (3): alpha times the projection of F_req onto D."""
    return alpha * project(F_req, zdef_dot, p)


def mechanical_energy(x, zr: float = 0.0, p: QuarterCarParameters = TABLE1) -> float:
    """Kinetic plus spring energy of the quarter car around equilibrium [J]."""
    zs, vs, zus, vus = (float(v) for v in x)
    return 0.5 * (
        p.ms * vs * vs
        + p.mus * vus * vus
        + p.ks * (zs - zus) ** 2
        + p.kt * (zus - zr) ** 2
    )


def resolve_tuning(defaults: dict, tuning: dict, keys: tuple[str, ...],
                   nonnegative: tuple[str, ...] = ()) -> dict[str, float]:
    """An estimator's tuning: ``defaults`` (the artifact's design) overridden by
    ``tuning``, every key checked: ``alpha0`` in [0, 1], the ``nonnegative`` ones finite and
    >= 0, all others finite and > 0 (ValueError naming the key and the allowed range)."""
    unknown = sorted(set(tuning) - set(keys))
    if unknown:
        raise ValueError(f"unknown tuning parameter(s) {unknown}; allowed: {list(keys)}")
    t = {k: float(defaults[k]) for k in keys}
    t.update({k: float(v) for k, v in tuning.items()})
    for k, v in t.items():
        if k == "alpha0":
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"alpha0 = {v!r} is not allowed: must be in [0, 1]")
        elif k in nonnegative:
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{k} = {v!r} is not allowed: must be finite and >= 0")
        elif not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{k} = {v!r} is not allowed: must be finite and > 0")
    return t
