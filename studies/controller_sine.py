"""|zr -> zdef| of the closed loop with the semi-active domain, from a 3 cm sine road.

    nice -n 10 .venv/bin/python studies/controller_sine.py

The linear design's Bode plot (docs/figures/bode.png) shows the unconstrained law; here the
plant's damper can only dissipate (alpha proj_D), so at low frequency the car follows the
road as a passive one does.
"""
from __future__ import annotations

import math

import controller_study as cs
import numpy as np

from synthesis import artifact as art_io


def amplitude_ratio(f: float, mode, design=None, config: str = "paper", A: float = 0.03,
                    T: float = 40.0) -> float:
    w = 2 * math.pi * f
    original = cs.road_of
    cs.road_of = lambda row: ((lambda t: (A * math.sin(w * t), A * w * math.cos(w * t))), T)
    try:
        m = cs.simulate(dict(road="sine", speed=0, alpha=1.0), mode, design, config=config,
                        record=True)
    finally:
        cs.road_of = original
    z = m["series"]["zdef"]
    return float(np.max(np.abs(z[len(z) // 2:])) / A)


if __name__ == "__main__":
    d = art_io.load().controller
    for f in (0.1, 0.3, 1.0):
        print(f"{f:4.1f} Hz: LPV paper {amplitude_ratio(f, ('lpv', 'nominal'), d):.4f}, "
              f"realistic {amplitude_ratio(f, ('lpv', 'nominal'), d, 'realistic'):.4f}, "
              f"passive c0 {amplitude_ratio(f, ('passive', cs.P.c0)):.4f}")
