"""Is the height sensor as noisy as declared? A check that no road and no fault can fool.

The kinematics zdef'' = zs'' - zus'' hold exactly, whatever the road, the damper or the
fault. So the second divided difference of the height sensor, less the same double integral
of the measured relative acceleration a_m = zs_ddot_m - zus_ddot_m (linear between samples),

    r_k = (z_k+1 - z_k) / h2 - (z_k - z_k-1) / h1 - (h1 (a_k-1 + 2 a_k) + h2 (2 a_k + a_k+1)) / 6

(h1, h2 the two steps), holds only the sensors' noise: var r = v_k+1 / h2^2 + v_k (1/h1 +
1/h2)^2 + v_k-1 / h1^2 for per-sample height-noise variances v (the declared SensorSpec),
plus the accelerometers' noise times h^2 / 6 and the error of the linear interpolation
(both below 1e-4 of it at 1 ms, the default noise, on ISO 8608 D at 90 km/h). The mean of
r^2 / var r over ``T`` (an EWMA) is the ratio of the true to the declared height-noise
variance: 1 for a sensor as declared (to a few per cent over 0.3 s), 4 for one twice as
noisy. It does not depend on the estimate of alpha, unlike the innovations of a filter
that models the damper force; it sees the height sensor, not the accelerometers.
"""

from __future__ import annotations

import math

from .sensors import SensorSpec


class HeightNoiseCheck:
    """EWMA over ``T`` of the normalised squared kinematic residual of the height sensor."""

    def __init__(self, spec: SensorSpec, T: float):
        if not (math.isfinite(T) and T > 0.0):
            raise ValueError(f"T_noise = {T!r} is not allowed: must be finite and > 0 s")
        self.spec, self.T = spec, float(T)
        self.ratio = 1.0  # the declared noise until the data say otherwise
        self.past: list[float] = []  # [z, a, v (its noise variance), h (its step)] x <= 2
        self._w: dict[float, float] = {}

    def weight(self, h: float) -> float:
        """EWMA weight at step h."""
        w = self._w.get(h)
        if w is None:
            if len(self._w) > 16:
                self._w.clear()
            w = self._w[h] = 1.0 - math.exp(-h / self.T)
        return w

    def step(self, h: float, zdef_m: float, a_m: float) -> None:
        """Take the sample h after the previous one."""
        v = self.spec.variance("zdef", h)
        past = self.past
        if len(past) == 8:
            z0, a0, v0, _, z1, a1, v1, h1 = past
            r = ((zdef_m - z1) / h - (z1 - z0) / h1
                 - (h1 * (a0 + 2.0 * a1) + h * (2.0 * a1 + a_m)) / 6.0)
            c = 1.0 / h1 + 1.0 / h
            var = v / (h * h) + v1 * c * c + v0 / (h1 * h1)
            self.ratio += self.weight(h) * (r * r / var - self.ratio)
            past[0:4] = past[4:8]
            past[4:8] = [zdef_m, a_m, v, h]
        else:
            past += [zdef_m, a_m, v, h]

    def get_state(self) -> dict:
        return {"ratio": self.ratio, "past": list(self.past)}

    def set_state(self, d: dict) -> None:
        ratio, past = float(d["ratio"]), [float(x) for x in d["past"]]
        if len(past) not in (0, 4, 8) or not all(math.isfinite(x) for x in [ratio] + past):
            raise ValueError("height-noise check state: ratio and past (0, 4 or 8 numbers) "
                             "must be finite")
        self.ratio, self.past = ratio, past
