"""Performance metrics of one run (the ``metrics.json`` keys of docs/interfaces.md, SI units).

Pure numpy: used by the co-simulation master (``master``) and by the monolithic
reference loop (``synthesis.closed_loop``) alike, so both report the same numbers.
"""

from __future__ import annotations

import numpy as np

ALPHA_BAND = 0.05  # alpha_hat is "settled" once it stays within this of the true alpha


def time_mean(t, x) -> float:
    """Time-weighted mean of the samples ``x(t)`` over [t0, tN] (trapezoidal rule), valid on
    any grid: the variable-step master's samples are not evenly spaced, and a plain mean
    would weigh densely sampled phases (the bump) more than quiet ones."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if len(t) < 2 or t[-1] <= t[0]:
        return float(x[0]) if len(x) else float("nan")
    return float(np.sum(np.diff(t) * 0.5 * (x[1:] + x[:-1])) / (t[-1] - t[0]))


def rms(t, x) -> float:
    """Time-weighted root mean square of ``x(t)`` (:func:`time_mean` of x^2)."""
    return float(np.sqrt(time_mean(t, np.square(np.asarray(x, dtype=float)))))


def settle_time(t: np.ndarray, estimate: np.ndarray, truth: float,
                band: float = ALPHA_BAND) -> float | None:
    """First time from which ``estimate`` stays within ``band`` of ``truth``; None if never."""
    outside = np.flatnonzero(np.abs(estimate - truth) > band)
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return None
    return float(t[outside[-1] + 1])


def signal_metrics(t, zs, zus, zdef, zs_ddot, F_tire, alpha_hat=None,
                   alpha: float | None = None) -> dict[str, float | None]:
    """Peaks and time-weighted RMS values over the whole run; estimator metrics if it was in
    the loop."""
    t = np.asarray(t, dtype=float)
    m: dict[str, float | None] = {
        "peak_zs": float(np.max(np.abs(zs))),
        "rms_zs": rms(t, zs),
        "peak_zus": float(np.max(np.abs(zus))),
        "peak_zdef": float(np.max(np.abs(zdef))),
        "rms_zs_ddot": rms(t, zs_ddot),
        "peak_zs_ddot": float(np.max(np.abs(zs_ddot))),
        "rms_F_tire": rms(t, F_tire),
    }
    if alpha_hat is not None and alpha is not None:
        m["alpha_hat_final"] = float(alpha_hat[-1])
        m["alpha_hat_settle_time"] = settle_time(t, np.asarray(alpha_hat), alpha)
    return m


def run_metrics(result, alpha: float | None = None) -> dict[str, float | None]:
    """:func:`signal_metrics` of a co-simulation result (``result.data``: a structured array
    with ``time`` and ``plant.*`` fields, as :class:`master.engine.results.Result` holds)."""
    d = result.data
    names = d.dtype.names
    return signal_metrics(d["time"], d["plant.zs"], d["plant.zus"], d["plant.zdef"],
                          d["plant.zs_ddot"], d["plant.F_tire"],
                          d["estimator.alpha_hat"] if "estimator.alpha_hat" in names else None,
                          alpha)
