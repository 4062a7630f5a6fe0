"""Performance metrics of one run (the ``metrics.json`` keys of docs/interfaces.md, SI units)
and the tables of a scenario's runs (``metrics.json``, ``metrics.md``).

Pure numpy: used by the co-simulation master (``master``) and by the monolithic
reference loop (``synthesis.closed_loop``) alike, so both report the same numbers.
"""

from __future__ import annotations

import json
from typing import NamedTuple

import numpy as np

from . import provenance

ALPHA_BAND = 0.05  # alpha_hat is "settled" once it stays within this of the true alpha
ALARM = 0.9  # alpha_hat below this: a fault is detected (a false alarm while healthy)
HEALTHY = 1.0 - 1e-9  # alpha(t) at least this: the damper is healthy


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


def tracking_metrics(t, alpha_hat, alpha) -> dict[str, float | None]:
    """How alpha_hat follows the true alpha(t) (both sampled at the times ``t``).

    * ``alpha_hat_mae``: time mean of |alpha_hat - alpha| over the second half of the run
      (the window [t0 + (t1 - t0) / 2, t1]: after the transients of a bump at the start);
    * ``alpha_hat_detect_time``: from the fault's onset (the first time alpha < ALARM) to
      the first time alpha_hat < ALARM after it [s]; None if there is no fault or it is
      never detected;
    * ``alpha_hat_false_alarm``: share of the healthy time (alpha = 1) with
      alpha_hat < ALARM (time-weighted); None if the damper is never healthy.
    """
    t, ah, a = (np.asarray(x, dtype=float) for x in (t, alpha_hat, alpha))
    late = t >= t[0] + 0.5 * (t[-1] - t[0])
    m: dict[str, float | None] = {"alpha_hat_mae": time_mean(t[late], np.abs(ah - a)[late]),
                                  "alpha_hat_detect_time": None,
                                  "alpha_hat_false_alarm": None}
    faulty = np.flatnonzero(a < ALARM)
    if faulty.size:
        onset = faulty[0]
        hits = np.flatnonzero(ah[onset:] < ALARM)
        if hits.size:
            m["alpha_hat_detect_time"] = float(t[onset + hits[0]] - t[onset])
    healthy = (a >= HEALTHY).astype(float)
    if healthy.any():  # time-weighted, like every metric (any grid)
        alarm = healthy * (ah < ALARM)
        m["alpha_hat_false_alarm"] = (float(time_mean(t, alarm) / time_mean(t, healthy))
                                      if time_mean(t, healthy) > 0 else float(alarm.max()))
    return m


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


J_PARTS = ("rms_zs_ddot", "peak_zdef", "rms_F_tire")


def performance_index(m: dict, reference: dict) -> dict[str, float]:
    """The performance index J of a run (README "Performance index J"): the mean of its RMS
    body acceleration, peak |zdef| and RMS dynamic tyre force, each divided by the same
    quantity of the healthy passive c0 car on the same road; lower is better, 1 is c0.

    ``m`` and ``reference``: :func:`signal_metrics` dicts (or any with the J_PARTS keys)."""
    ratios = {}
    for key in J_PARTS:
        ref = reference[key]
        if not (ref is not None and np.isfinite(ref) and ref > 0.0):
            raise ValueError(f"reference {key} = {ref!r} is not allowed: J needs a positive "
                             "finite reference (a road that moves the car)")
        ratios[key] = float(m[key]) / float(ref)
    return {"J": float(np.mean(list(ratios.values()))), "zs_ddot": ratios["rms_zs_ddot"],
            "zdef": ratios["peak_zdef"], "F_tire": ratios["rms_F_tire"]}


def run_metrics(result, alpha: float | None = None) -> dict[str, float | None]:
    """:func:`signal_metrics` of a co-simulation result (``result.data``: a structured array
    with ``time`` and ``plant.*`` fields, as :class:`master.engine.results.Result` holds).

    Where the true fault ``fault.alpha`` is recorded it is the truth: its value if it is
    constant (else ``alpha``) for the settle time, and its trace for
    :func:`tracking_metrics`, added when the estimator was in the loop."""
    d = result.data
    names = d.dtype.names
    alpha_hat = d["estimator.alpha_hat"] if "estimator.alpha_hat" in names else None
    trace = d["fault.alpha"] if "fault.alpha" in names else None
    if trace is not None and trace.size and np.all(trace == trace[0]):
        alpha = float(trace[0])
    m = signal_metrics(d["time"], d["plant.zs"], d["plant.zus"], d["plant.zdef"],
                       d["plant.zs_ddot"], d["plant.F_tire"], alpha_hat, alpha)
    if alpha_hat is not None and trace is not None:
        m.update(tracking_metrics(d["time"], alpha_hat, trace))
    return m


def metric_names() -> tuple[str, ...]:
    """Every name :func:`run_metrics` may give (a run with the estimator in the loop and
    the true fault recorded), in its order."""
    from types import SimpleNamespace

    fields = ["time", "plant.zs", "plant.zus", "plant.zdef", "plant.zs_ddot", "plant.F_tire",
              "estimator.alpha_hat", "fault.alpha"]
    data = np.zeros(3, dtype=[(f, "f8") for f in fields])
    data["time"] = (0.0, 1.0, 2.0)
    data["fault.alpha"] = (1.0, 0.5, 0.5)
    return tuple(run_metrics(SimpleNamespace(data=data), 1.0))


def relative_change(new: float | None, ref: float | None) -> float | None:
    """100 (new - ref) / |ref| [%]; None where either is missing or ``ref`` is 0."""
    if new is None or ref is None or ref == 0:
        return None
    return 100.0 * (new - ref) / abs(ref)


class Column(NamedTuple):
    """A column of ``metrics.md``: the metric, its unit and whether a "% vs" row compares
    it (a relative change of an estimate or of a settling time says nothing)."""

    key: str
    unit: str
    relative: bool = True


COLUMNS = (Column("peak_zs", "m"), Column("rms_zs", "m"), Column("peak_zus", "m"),
           Column("peak_zdef", "m"), Column("rms_zs_ddot", "m/s²"),
           Column("peak_zs_ddot", "m/s²"), Column("rms_F_tire", "N"),
           Column("alpha_hat_final", "1", False), Column("alpha_hat_settle_time", "s", False),
           Column("alpha_hat_mae", "1", False), Column("alpha_hat_detect_time", "s", False),
           Column("alpha_hat_false_alarm", "1", False))
# the "% vs" rows of metrics.md: (run, reference run), where both are in the table
COMPARISONS = (("ftc", "nominal"), ("ftc_healthy", "nominal_healthy"))


def table_json(scenario: str, runs: dict[str, dict]) -> str:
    """``metrics.json``: ``{scenario, environment, runs: {run: metrics}}``, the environment
    that computed them (:func:`fmus.provenance.environment`)."""
    doc = {"scenario": scenario, "environment": provenance.environment().as_dict(),
           "runs": runs}
    return json.dumps(doc, indent=2, sort_keys=True) + "\n"


def table_markdown(runs: dict[str, dict]) -> str:
    """``metrics.md``: one row per run over the :data:`COLUMNS` some run has, then a
    "% vs" row for each pair of :data:`COMPARISONS` in the table."""
    cols = [c for c in COLUMNS if any(c.key in m for m in runs.values())]
    lines = ["| run | " + " | ".join(f"{c.key} ({c.unit})" for c in cols) + " |",
             "|---" * (len(cols) + 1) + "|"]
    for name, m in runs.items():
        cells = ["-" if m.get(c.key) is None else f"{m[c.key]:.4g}" for c in cols]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    for a, b in COMPARISONS:
        if a in runs and b in runs:
            cells = [_percent(runs[a].get(c.key), runs[b].get(c.key)) if c.relative else ""
                     for c in cols]
            lines.append(f"| {a} vs {b} (%) | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _percent(new: float | None, ref: float | None) -> str:
    change = relative_change(new, ref)
    return "-" if change is None else f"{change:+.1f}"
