"""The compiled kernels against the Python reference code on rows of the envelope.

The in-process reference loop (``synthesis.closed_loop.simulate``, the loop the FMUs are
bit-identical to) runs each row twice, once on the compiled kernels and once on the Python
code (``fmus.core.native.KERNELS = None``): LPV-FTC, ISO 8608 roads A, B, D, 30 and 90 km/h,
alpha 0.5 and 1, 20 s, both configurations. Printed per row: the largest difference of any
signal over its scale, and two metrics on each path (RMS zs_ddot, alpha_hat MAE).

    .venv/bin/python studies/kernels_vs_python.py
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from fmus.core import native
from synthesis.artifact import load
from synthesis.closed_loop import simulate


def main() -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    if native.KERNELS is None:
        print(f"the compiled kernels are not loaded: {native.REASON}", file=sys.stderr)
        return 1
    art = load()
    kernels = native.KERNELS
    print("| config | road | speed (km/h) | alpha | max diff / scale | RMS zs_ddot (m/s²) "
          "kernels / Python | alpha_hat MAE kernels / Python |")
    print("|---|---|---|---|---|---|---|")
    try:
        for config in ("realistic", "paper"):
            for road_class in (1, 2, 4):
                for speed in (30.0, 90.0):
                    for alpha in (0.5, 1.0):
                        kw = dict(alpha=alpha, mode="ftc", config=config, t_end=20.0,
                                  road={"profile": 2, "road_class": road_class,
                                        "speed": speed, "seed": 3})
                        native.KERNELS = kernels
                        fast = simulate(art, **kw)
                        native.KERNELS = None
                        slow = simulate(art, **kw)
                        diff = max(float(np.max(np.abs(fast[k] - v)))
                                   / max(float(np.max(np.abs(v))), 1e-12)
                                   for k, v in slow.items() if np.all(np.isfinite(v)))

                        def rms(r):
                            return float(np.sqrt(np.mean(r["zs_ddot"] ** 2)))

                        def mae(r, a=alpha):
                            return float(np.mean(np.abs(r["alpha_hat"] - a)))

                        print(f"| {config} | ISO {'ABCD'[road_class - 1]} | {speed:.0f} | "
                              f"{alpha:g} | {diff:.1e} | {rms(fast):.6f} / {rms(slow):.6f} | "
                              f"{mae(fast):.6f} / {mae(slow):.6f} |")
    finally:
        native.KERNELS = kernels
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
