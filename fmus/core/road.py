"""Road profile under the wheel: the raised-cosine bump of the paper's section 5 (a row of
them: a train of speed bumps; a negative height: a pothole) and ISO 8608 random roads."""

from __future__ import annotations

import math


def bump(t: float, height: float, start: float, duration: float) -> tuple[float, float]:
    """Road height and rate (zr, zr_dot) of a raised-cosine bump at time ``t``.

    zr = h/2 (1 - cos(2 pi (t - t0) / T)) on [t0, t0 + T], 0 elsewhere. The wheel
    crosses a bump of length speed * T; at 30 km/h and T = 0.5 s that is 4.17 m
    (:func:`bump_duration` gives T from the length and the speed).
    """
    if duration <= 0.0 or t < start or t > start + duration:
        return 0.0, 0.0
    w = 2.0 * math.pi / duration
    phase = w * (t - start)
    return 0.5 * height * (1.0 - math.cos(phase)), 0.5 * height * w * math.sin(phase)


def bump_train(t: float, height: float, start: float, duration: float, count: int,
               period: float) -> tuple[float, float]:
    """``count`` raised-cosine bumps, the i-th from start + i period (period >= duration:
    they do not overlap)."""
    if count > 1 and t > start + duration:
        i = min(int((t - start) // period), count - 1)
        return bump(t, height, start + i * period, duration)
    return bump(t, height, start, duration)


# The paper's bump: 0.5 s on the wheel at 30 km/h, i.e. 4.17 m long.
PAPER_SPEED = 30.0  # [km/h]
PAPER_BUMP_LENGTH = PAPER_SPEED / 3.6 * 0.5  # [m]


def bump_duration(length: float, speed_kmh: float) -> float:
    """Time [s] the wheel spends on a bump of ``length`` [m] at ``speed_kmh``."""
    return length / (speed_kmh / 3.6)


def bump_problems(height: float, start: float, length: float, speed: float,
                  count: int = 1, spacing: float = math.inf) -> list[str]:
    """Violations of the allowed parameter ranges (empty if valid)."""
    out = []
    if not (isinstance(count, int) and count >= 1):
        out.append(f"bump_count = {count!r} is not allowed: must be an integer >= 1")
    elif count > 1 and not (math.isfinite(spacing) and spacing >= length):
        out.append(f"bump_spacing = {spacing!r} is not allowed: must be finite and >= "
                   f"bump_length = {length!r} m (the bumps of a train do not overlap)")
    if not math.isfinite(height) or abs(height) > 1.0:
        out.append(f"bump_height = {height!r} is not allowed: must be finite, |h| <= 1 m")
    if not math.isfinite(start) or start < 0.0:
        out.append(f"bump_start = {start!r} is not allowed: must be finite and >= 0 s")
    if not (math.isfinite(length) and length > 0.0):
        out.append(f"bump_length = {length!r} is not allowed: must be finite and > 0 m")
    if not (math.isfinite(speed) and speed > 0.0):
        out.append(f"speed = {speed!r} is not allowed: must be finite and > 0 km/h")
    return out


# ISO 8608 road classes A..H: displacement PSD Gd(n0) at n0 = 0.1 cycle/m (geometric
# means of the class bounds), Gd(n) = Gd(n0) (n / n0)^-2.
ISO8608_GD0 = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}
ISO8608_N0 = 0.1  # [cycle/m]
ISO8608_BAND = (0.011, 2.83)  # [cycle/m] spatial frequency band of the standard


class Iso8608Road:
    """Random road of an ISO 8608 class as a sum of cosines (deterministic for a seed).

    zr(t) = w(t) sum_i A_i cos(2 pi n_i v t + phi_i), A_i = sqrt(2 Gd(n_i) dn) over n_waves
    slots of width dn across the standard's band, n_i drawn uniformly inside its slot and
    phases uniformly, from ``seed``: with evenly spaced n_i the road would repeat every
    1 / dn (71 m); with the frequencies drawn it does not repeat, and the PSD of every slot
    is the standard's. w(t) is a raised-cosine fade-in over ``fade`` seconds so the car
    starts from rest on a flat road. A seed is one road: driven at another speed, the same
    road in another time scale.
    """

    def __init__(self, road_class: str, speed_kmh: float, seed: int, n_waves: int = 200,
                 fade: float = 1.0):
        import numpy as np

        if road_class not in ISO8608_GD0:
            raise ValueError(f"road class {road_class!r} is not allowed: must be one of A..H")
        if not (math.isfinite(speed_kmh) and speed_kmh > 0.0):
            raise ValueError(f"speed = {speed_kmh!r} is not allowed: must be > 0 km/h")
        lo, hi = ISO8608_BAND
        dn = (hi - lo) / n_waves
        rng = np.random.default_rng(seed)
        self.phase = rng.uniform(0.0, 2.0 * math.pi, n_waves)
        n = lo + dn * (np.arange(n_waves) + rng.uniform(0.0, 1.0, n_waves))
        gd = ISO8608_GD0[road_class] * (n / ISO8608_N0) ** -2
        self._np = np
        self.amp = np.sqrt(2.0 * gd * dn)
        self.w = 2.0 * math.pi * n * speed_kmh / 3.6  # [rad/s]
        self.fade = float(fade)

    def __call__(self, t: float) -> tuple[float, float]:
        np = self._np
        arg = self.w * t + self.phase
        z = float(np.dot(self.amp, np.cos(arg)))
        zd = float(-np.dot(self.amp * self.w, np.sin(arg)))
        if t < self.fade:
            k = math.pi / self.fade
            f, fd = 0.5 * (1.0 - math.cos(k * t)), 0.5 * k * math.sin(k * t)
            return f * z, f * zd + fd * z
        return z, zd
