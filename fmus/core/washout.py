"""Washout (leaky) integrator: an absolute velocity or displacement from an accelerometer.

x' = u - x / tau. Above 1 / tau it integrates (at the 1.5 Hz body mode with tau = 2 s the
phase error is 3 degrees); below, it forgets, so the accelerometer's noise and bias do not
make the estimate wander (a white noise of density q gives a stationary variance q tau / 2,
a bias b an offset b tau). Sampled: u linear between samples (trapezoid), the decay exact.
"""

from __future__ import annotations

import math


class Washout:
    """Leaky integrator of a sampled signal, time constant ``tau``."""

    def __init__(self, tau: float):
        if not (math.isfinite(tau) and tau > 0.0):
            raise ValueError(f"tau = {tau!r} is not allowed: must be finite and > 0 s")
        self.tau = float(tau)
        self.x = 0.0
        self.u_prev: float | None = None
        self._decay: tuple[float, float] = (math.nan, math.nan)  # (h, exp(-h / tau))

    def decay(self, h: float) -> float:
        """exp(-h / tau), cached for the last h."""
        if self._decay[0] != h:
            self._decay = (h, math.exp(-h / self.tau))
        return self._decay[1]

    def step(self, h: float, u: float) -> float:
        """Advance by h to the new sample ``u``; returns the new value."""
        d = self.decay(h)
        u0 = u if self.u_prev is None else self.u_prev
        self.x = d * self.x + 0.5 * h * (d * u0 + u)
        self.u_prev = float(u)
        return self.x

    def get_state(self) -> dict:
        return {"x": self.x, "u_prev": self.u_prev}

    def set_state(self, d: dict) -> None:
        x = float(d["x"])
        u_prev = None if d["u_prev"] is None else float(d["u_prev"])
        if not math.isfinite(x) or (u_prev is not None and not math.isfinite(u_prev)):
            raise ValueError("washout state must be finite")
        self.x, self.u_prev = x, u_prev
