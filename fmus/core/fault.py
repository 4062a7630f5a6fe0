"""Time profiles of the damper efficiency alpha(t) (the oil-leakage fault of eq. 3)."""

from __future__ import annotations

import math

CONSTANT, STEP, RAMP, SQUARE = 1, 2, 3, 4
SHAPES = {CONSTANT: "constant", STEP: "step", RAMP: "ramp", SQUARE: "square wave"}


def profile_problems(shape: int, alpha0: float, alpha1: float, t0: float, t1: float,
                     period: float) -> list[str]:
    """Violations of the allowed parameter ranges (empty if valid)."""
    out = []
    if shape not in SHAPES:
        out.append(f"shape = {shape!r} is not allowed: must be 1 (constant), 2 (step), "
                   "3 (ramp) or 4 (square wave)")
    for name, v in (("alpha0", alpha0), ("alpha1", alpha1)):
        if not (math.isfinite(v) and 0.0 <= v <= 1.0):
            out.append(f"{name} = {v!r} is not allowed: must be in [0, 1]")
    if not (math.isfinite(t0) and t0 >= 0.0):
        out.append(f"t0 = {t0!r} is not allowed: must be finite and >= 0 s")
    if shape == RAMP and not (math.isfinite(t1) and t1 > t0):
        out.append(f"t1 = {t1!r} is not allowed: the ramp must end after t0 = {t0!r} s")
    if shape == SQUARE and not (math.isfinite(period) and period > 0.0):
        out.append(f"period = {period!r} is not allowed: must be finite and > 0 s")
    return out


def alpha_at(t: float, shape: int, alpha0: float, alpha1: float, t0: float, t1: float,
             period: float) -> float:
    """alpha(t): ``constant`` alpha0; ``step`` alpha0 before t0, alpha1 from t0 on; ``ramp``
    alpha0 until t0, linear to alpha1 at t1, then alpha1; ``square wave`` alpha0 before t0,
    then alpha0 for the first half of every period and alpha1 for the second half."""
    if shape == CONSTANT or t < t0:
        return alpha0
    if shape == STEP:
        return alpha1
    if shape == RAMP:
        if t >= t1:
            return alpha1
        return alpha0 + (alpha1 - alpha0) * (t - t0) / (t1 - t0)
    return alpha0 if ((t - t0) % period) < 0.5 * period else alpha1
