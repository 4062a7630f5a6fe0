"""What a car measures: noisy, biased, quantised samples of the plant's true signals.

Three sensors of a semi-active suspension ECU: the suspension height sensor (deflection
zdef), a MEMS accelerometer on the body (zs_ddot) and one on the wheel carrier (zus_ddot).
No derived signal is measured: a deflection *rate* is not a sensor.

Noise model: band-limited white noise of constant density. ``sigma`` is the standard
deviation of one sample at the reference sampling period ``H_REF`` = 1 ms; a sample taken
after a communication step h has the standard deviation sigma * sqrt(H_REF / h) (the
anti-aliasing filter of a sensor sampled at 1/h passes a band proportional to 1/h). The
measurement at a communication point is

    y = quantise(true + bias + noise),  quantise(v) = q * floor(v / q + 1/2)  (q > 0)

with one new noise sample per communication step, drawn from a PCG64 generator seeded by
``seed``: deterministic per seed, and the generator state is part of the saved state.

Speed: the standard normals are drawn BLOCK samples at a time (numpy's Generator gives the
same sequence and the same final state whether it draws one value or many at a time); the
saved generator state is that after the samples used so far, as if drawn one by one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

H_REF = 1e-3  # [s] sampling period at which sigma is the per-sample standard deviation
CHANNELS = ("zdef", "zs_ddot", "zus_ddot")
UNITS = {"zdef": "m", "zs_ddot": "m/s2", "zus_ddot": "m/s2"}
# Defaults: a 0.1 mm height sensor, automotive MEMS accelerometers (body, wheel).
DEFAULT_SIGMA = {"zdef": 1e-4, "zs_ddot": 0.05, "zus_ddot": 0.5}
SEED_MAX = 2**31 - 1
# The sensor specification: the parameter names the Sensors FMU, the estimator and the
# controller share (one declaration per system: what the ECU is told about its sensors).
SPEC = tuple(f"{kind}_{c}" for kind in ("sigma", "q") for c in CHANNELS)
_PART = {"zdef": "height sensor (suspension deflection)",
         "zs_ddot": "body accelerometer", "zus_ddot": "wheel accelerometer"}
# name -> (unit, description, default) of every SPEC parameter
SPEC_DOC = {
    **{f"sigma_{c}": (UNITS[c], f"Declared sensor: noise standard deviation of the "
                      f"{_PART[c]} per sample at 1 kHz (sqrt(1 ms / h) times that at a step "
                      "h: constant noise density)", DEFAULT_SIGMA[c]) for c in CHANNELS},
    **{f"q_{c}": (UNITS[c], f"Declared sensor: quantisation step of the {_PART[c]} (0: "
                  "none)", 0.0) for c in CHANNELS},
}


@dataclass(frozen=True)
class SensorSpec:
    """The declared sensors: noise std per sample at H_REF and quantisation step (0: none)
    of each channel. The variance of one sample at a step h is sigma^2 H_REF / h + q^2 / 12
    (white noise of constant density; rounding error uniform over one step)."""

    sigma_zdef: float = DEFAULT_SIGMA["zdef"]
    sigma_zs_ddot: float = DEFAULT_SIGMA["zs_ddot"]
    sigma_zus_ddot: float = DEFAULT_SIGMA["zus_ddot"]
    q_zdef: float = 0.0
    q_zs_ddot: float = 0.0
    q_zus_ddot: float = 0.0

    def __post_init__(self):
        problems = [f"{name} = {getattr(self, name)!r} is not allowed: must be finite and "
                    f">= 0 {UNITS[name.split('_', 1)[1]]}" for name in SPEC
                    if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0)]
        if problems:
            raise ValueError("; ".join(problems))

    def variance(self, channel: str, h: float) -> float:
        """Variance of one sample of ``channel`` at the step h."""
        s, q = getattr(self, f"sigma_{channel}"), getattr(self, f"q_{channel}")
        return s * s * (H_REF / h) + q * q / 12.0


DEFAULT_SPEC = SensorSpec()
BLOCK = 1024  # samples (of the three channels) drawn at once


class Sensors:
    """Noise generator and measurement function of the three channels (order CHANNELS)."""

    def __init__(self, sigma: tuple[float, float, float], bias: tuple[float, float, float],
                 quantum: tuple[float, float, float], seed: int):
        problems = []
        for kind, values, lo_ok in (("sigma", sigma, True), ("bias", bias, False),
                                    ("q", quantum, True)):
            for ch, v in zip(CHANNELS, values):
                name = f"{kind}_{ch}"
                if not math.isfinite(v) or (lo_ok and v < 0.0):
                    rule = "finite and >= 0" if lo_ok else "finite"
                    problems.append(f"{name} = {v!r} is not allowed: must be {rule} "
                                    f"{UNITS[ch]}")
        if not (isinstance(seed, int) and 0 <= seed <= SEED_MAX):
            problems.append(f"seed = {seed!r} is not allowed: must be an integer in "
                            f"[0, {SEED_MAX}]")
        if problems:
            raise ValueError("; ".join(problems))
        self.sigma = tuple(float(v) for v in sigma)
        self.bias = tuple(float(v) for v in bias)
        self.quantum = tuple(float(v) for v in quantum)
        self._scale = (H_REF, 1.0)  # (h, sqrt(H_REF / h))
        self._restart(np.random.PCG64(seed).state)
        self.noise = self._draw(H_REF)

    def _restart(self, state: dict) -> None:
        """The generator at ``state``, no block drawn yet."""
        bg = np.random.PCG64()
        bg.state = state
        self.rng = np.random.Generator(bg)
        self._start = bg.state  # the state before the current block
        self._block: list[float] = []
        self._used = 0

    def _draw(self, h: float) -> tuple[float, float, float]:
        if self._scale[0] != h:
            self._scale = (h, math.sqrt(H_REF / h))
        scale = self._scale[1]
        i = self._used
        if i + 3 > len(self._block):
            self._start = self.rng.bit_generator.state
            self._block = self.rng.standard_normal(3 * BLOCK).tolist()
            i = 0
        self._used = i + 3
        z = self._block
        s0, s1, s2 = self.sigma
        return (s0 * scale * z[i], s1 * scale * z[i + 1], s2 * scale * z[i + 2])

    def generator_state(self) -> dict:
        """The PCG64 state after the normals used so far (as if drawn one at a time)."""
        bg = np.random.PCG64()
        bg.state = self._start
        np.random.Generator(bg).standard_normal(self._used)
        return bg.state

    def step(self, h: float) -> None:
        """A new noise sample for the communication point t + h."""
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"h = {h!r} is not allowed: must be finite and > 0")
        self.noise = self._draw(float(h))

    def measure(self, true: tuple[float, float, float]) -> tuple[float, float, float]:
        """The three measurements of the true signals (zdef, zs_ddot, zus_ddot) now."""
        v0, v1, v2 = true
        b0, b1, b2 = self.bias
        n0, n1, n2 = self.noise
        y0, y1, y2 = v0 + b0 + n0, v1 + b1 + n1, v2 + b2 + n2
        q0, q1, q2 = self.quantum
        return (q0 * math.floor(y0 / q0 + 0.5) if q0 > 0.0 else y0,
                q1 * math.floor(y1 / q1 + 0.5) if q1 > 0.0 else y1,
                q2 * math.floor(y2 / q2 + 0.5) if q2 > 0.0 else y2)

    def get_state(self) -> dict:
        return {"rng": self.generator_state(), "noise": list(self.noise)}

    def set_state(self, d: dict) -> None:
        noise = tuple(float(v) for v in d["noise"])
        if len(noise) != 3 or not all(math.isfinite(v) for v in noise):
            raise ValueError("sensor state: noise must be 3 finite numbers")
        state = d["rng"]
        if not isinstance(state, dict) or state.get("bit_generator") != "PCG64":
            raise ValueError("sensor state: rng must be a PCG64 state")
        self._restart(state)
        self.noise = noise
