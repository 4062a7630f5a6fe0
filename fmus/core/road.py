"""Road profile under the wheel: the raised-cosine bump of the paper's section 5."""

from __future__ import annotations

import math


def bump(t: float, height: float, start: float, duration: float) -> tuple[float, float]:
    """Road height and rate (zr, zr_dot) of a raised-cosine bump at time ``t``.

    zr = h/2 (1 - cos(2 pi (t - t0) / T)) on [t0, t0 + T], 0 elsewhere. The wheel
    crosses a bump of length speed * T; at 30 km/h and T = 0.5 s that is 4.17 m.
    """
    if duration <= 0.0 or t < start or t > start + duration:
        return 0.0, 0.0
    w = 2.0 * math.pi / duration
    phase = w * (t - start)
    return 0.5 * height * (1.0 - math.cos(phase)), 0.5 * height * w * math.sin(phase)


def bump_problems(height: float, start: float, duration: float, speed: float) -> list[str]:
    """Violations of the allowed parameter ranges (empty if valid)."""
    out = []
    if not math.isfinite(height) or abs(height) > 1.0:
        out.append(f"bump_height = {height!r} is not allowed: must be finite, |h| <= 1 m")
    if not math.isfinite(start) or start < 0.0:
        out.append(f"bump_start = {start!r} is not allowed: must be finite and >= 0 s")
    if not (math.isfinite(duration) and duration > 0.0):
        out.append(f"bump_duration = {duration!r} is not allowed: must be finite and > 0 s")
    if not (math.isfinite(speed) and speed > 0.0):
        out.append(f"speed = {speed!r} is not allowed: must be finite and > 0 km/h")
    return out
