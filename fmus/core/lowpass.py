"""Second-order Butterworth low-pass, sampled: the same continuous-time filter at any step.

Bilinear transform with the cutoff prewarped, so the discrete filter matches the
continuous one at the cutoff for every sampling period h (h << 1 / f_c). Unit DC gain.
Direct form II transposed; ``noise_gain`` = sum of the squared impulse response, the
variance a white sample sequence of unit variance keeps through the filter.
"""

from __future__ import annotations

import math


def butterworth2(f_c: float, h: float) -> tuple[float, float, float, float, float]:
    """(b0, b1, b2, a1, a2) of y = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) u."""
    if not (math.isfinite(f_c) and f_c > 0.0 and math.isfinite(h) and h > 0.0):
        raise ValueError(f"low-pass cutoff {f_c!r} Hz and step {h!r} s must be finite, > 0")
    if f_c * h >= 0.45:
        raise ValueError(f"low-pass cutoff {f_c!r} Hz must be below the Nyquist rate of "
                         f"h = {h!r} s")
    k = math.tan(math.pi * f_c * h)
    q = math.sqrt(2.0)
    norm = 1.0 / (1.0 + q * k + k * k)
    b0 = k * k * norm
    return b0, 2.0 * b0, b0, 2.0 * (k * k - 1.0) * norm, (1.0 - q * k + k * k) * norm


def noise_gain(coef: tuple[float, ...], n: int = 20000) -> float:
    """Sum of the squared impulse response (white-noise variance gain)."""
    b0, b1, b2, a1, a2 = coef
    s1 = s2 = 0.0
    total = 0.0
    u = 1.0
    for _ in range(n):
        y = b0 * u + s1
        s1 = b1 * u - a1 * y + s2
        s2 = b2 * u - a2 * y
        total += y * y
        u = 0.0
    return total


class LowPass:
    """Several signals through the same second-order low-pass (one state pair each)."""

    def __init__(self, f_c: float, n: int):
        self.f_c = float(f_c)
        self.n = int(n)
        self.s = [0.0] * (2 * self.n)
        self.started = False
        self._coef: tuple[float, tuple] = (math.nan, ())

    def coefficients(self, h: float) -> tuple[float, ...]:
        if self._coef[0] != h:
            self._coef = (h, butterworth2(self.f_c, h))
        return self._coef[1]

    def step(self, h: float, u: list[float]) -> list[float]:
        """Filter one sample of each signal; the first sample starts the filters at rest
        on it (steady state), so a constant input passes without a transient."""
        b0, b1, b2, a1, a2 = self.coefficients(h)
        s = self.s
        if not self.started:
            for i, x in enumerate(u):  # steady state at x: y = x
                s[2 * i] = x - b0 * x
                s[2 * i + 1] = b2 * x - a2 * x
            self.started = True
        out = []
        for i, x in enumerate(u):
            y = b0 * x + s[2 * i]
            s[2 * i] = b1 * x - a1 * y + s[2 * i + 1]
            s[2 * i + 1] = b2 * x - a2 * y
            out.append(y)
        return out

    def get_state(self) -> dict:
        return {"s": list(self.s), "started": self.started}

    def set_state(self, d: dict) -> None:
        s = [float(v) for v in d["s"]]
        if len(s) != 2 * self.n or not all(math.isfinite(v) for v in s):
            raise ValueError(f"low-pass state must be {2 * self.n} finite numbers")
        self.s, self.started = s, bool(d["started"])
