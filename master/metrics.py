"""Performance metrics of one run (DESIGN.md ``metrics.json`` keys, SI units)."""

from __future__ import annotations

import numpy as np

from .results import Result

ALPHA_BAND = 0.05  # alpha_hat is "settled" once it stays within this of the true alpha


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def settle_time(t: np.ndarray, estimate: np.ndarray, truth: float,
                band: float = ALPHA_BAND) -> float | None:
    """First time from which ``estimate`` stays within ``band`` of ``truth``; None if never."""
    outside = np.flatnonzero(np.abs(estimate - truth) > band)
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return None
    return float(t[outside[-1] + 1])


def run_metrics(result: Result, alpha: float | None = None) -> dict[str, float | None]:
    """Peaks and RMS values over the whole run; estimator metrics if it was in the loop."""
    d = result.data
    m: dict[str, float | None] = {
        "peak_zs": float(np.max(np.abs(d["plant.zs"]))),
        "rms_zs": _rms(d["plant.zs"]),
        "peak_zus": float(np.max(np.abs(d["plant.zus"]))),
        "peak_zdef": float(np.max(np.abs(d["plant.zdef"]))),
        "rms_zs_ddot": _rms(d["plant.zs_ddot"]),
        "peak_zs_ddot": float(np.max(np.abs(d["plant.zs_ddot"]))),
        "rms_F_tire": _rms(d["plant.F_tire"]),
    }
    if "estimator.alpha_hat" in d.dtype.names and alpha is not None:
        a = d["estimator.alpha_hat"]
        m["alpha_hat_final"] = float(a[-1])
        m["alpha_hat_settle_time"] = settle_time(d["time"], a, alpha)
    return m
