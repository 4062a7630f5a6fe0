"""Performance metrics of one run (the ``metrics.json`` keys of docs/interfaces.md, SI units)
and the tables of a scenario's runs (``metrics.json``, ``metrics.md``).

Pure numpy: used by the co-simulation master (``master``) and by the monolithic
reference loop (``synthesis.closed_loop``) alike, so both report the same numbers.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import NamedTuple

import numpy as np

from . import provenance

GRAVITY = 9.81  # [m/s^2] for the static tyre load (ms + mus) g
TRAVEL_LIMIT = 0.08  # [m] default usable deflection either side of the static position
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
                   alpha: float | None = None, *, static_load: float | None = None,
                   travel_limit: float = TRAVEL_LIMIT) -> dict[str, float | None]:
    """Peaks and time-weighted RMS values over the whole run, the field's comfort, road
    holding and travel figures (:func:`field_metrics`); estimator metrics if it was in the
    loop."""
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
    m.update(field_metrics(t, zs_ddot, F_tire, zdef, static_load=static_load,
                           travel_limit=travel_limit))
    if alpha_hat is not None and alpha is not None:
        m["alpha_hat_final"] = float(alpha_hat[-1])
        m["alpha_hat_settle_time"] = settle_time(t, np.asarray(alpha_hat), alpha)
    return m


J_PARTS = ("rms_zs_ddot", "peak_zdef", "rms_F_tire")


def performance_index(m: dict, reference: dict) -> dict[str, float]:
    """The performance index J of a run (docs/results.md, "Performance index J"): the mean
    of its RMS body acceleration, peak |zdef| and RMS dynamic tyre force, each divided by the same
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


def run_metrics(result, alpha: float | None = None, *,
                travel_limit: float = TRAVEL_LIMIT) -> dict[str, float | None]:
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
                       d["plant.zs_ddot"], d["plant.F_tire"], alpha_hat, alpha,
                       travel_limit=travel_limit)
    if alpha_hat is not None and trace is not None:
        m.update(tracking_metrics(d["time"], alpha_hat, trace))
    return m


def metric_names() -> tuple[str, ...]:
    """Every name :func:`run_metrics` may give (a run with the estimator in the loop and
    the true fault recorded), in its order."""
    from types import SimpleNamespace

    fields = ["time", "plant.zs", "plant.zus", "plant.zdef", "plant.zs_ddot", "plant.F_tire",
              "estimator.alpha_hat", "fault.alpha"]
    n = 1000  # 1 s at 1 ms: a sampling rate the comfort weighting accepts
    data = np.zeros(n, dtype=[(f, "f8") for f in fields])
    data["time"] = np.arange(n) * 1e-3
    data["fault.alpha"] = np.where(data["time"] < 0.5, 1.0, 0.5)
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
           Column("wk_rms_zs_ddot", "m/s²"), Column("rms_tyre_load", "1"),
           Column("travel_used", "1"),
           Column("alpha_hat_final", "1", False), Column("alpha_hat_settle_time", "s", False),
           Column("alpha_hat_mae", "1", False), Column("alpha_hat_detect_time", "s", False),
           Column("alpha_hat_false_alarm", "1", False))
# the "% vs" rows of metrics.md: (run, reference run), where both are in the table
COMPARISONS = (("ftc", "nominal"), ("ftc_healthy", "nominal_healthy"))


Start = float | int | bool


@dataclass(frozen=True)
class RunSetup:
    """What one run was: its label, every start value that differs from the FMUs'
    defaults and the ``--set`` values applied to it (``instance.variable -> value``)."""

    label: str
    start_values: dict[str, Start] = field(default_factory=dict)
    overrides: dict[str, Start] = field(default_factory=dict)


@dataclass(frozen=True)
class ScenarioSetup:
    """What a result set was computed from: the scenario, its configuration (``paper`` or
    ``realistic``), the command, the co-simulation options, the ``--set`` assignments as
    given and each run's :class:`RunSetup`."""

    scenario: str
    configuration: str
    command: str = ""
    options: dict[str, object] = field(default_factory=dict)
    overrides: tuple[str, ...] = ()
    runs: dict[str, RunSetup] = field(default_factory=dict)


def table_json(scenario: str, runs: dict[str, dict], setup: ScenarioSetup | None = None) -> str:
    """``metrics.json``: ``{scenario, environment, runs: {run: metrics}}``, the environment
    that computed them (:func:`fmus.provenance.environment`) and, given ``setup``, its
    fields (``configuration``, ``command``, ``options``, ``overrides`` and ``setup``: per
    run its label, start values and overrides)."""
    doc: dict = {"scenario": scenario, "environment": provenance.environment().as_dict(),
                 "runs": runs}
    if setup is not None:
        doc.update(configuration=setup.configuration, command=setup.command,
                   options=setup.options, overrides=list(setup.overrides),
                   setup={name: asdict(r) for name, r in setup.runs.items()})
    return json.dumps(doc, indent=2, sort_keys=True) + "\n"


def _assignments(values: dict[str, Start]) -> str:
    def text(v: Start) -> str:
        if isinstance(v, bool):
            return str(v).lower()
        if isinstance(v, float) and v.is_integer() and abs(v) < 1e15:
            return str(int(v))
        return repr(v)

    return ", ".join(f"`{k}={text(v)}`" for k, v in values.items()) or "-"


def setup_markdown(setup: ScenarioSetup) -> list[str]:
    """The head of ``metrics.md``: what was run, then one row per run."""
    opts = ", ".join(f"{k} {v}" for k, v in setup.options.items() if v is not None)
    given = ", ".join(f"`{o}`" for o in setup.overrides) or "none"
    lines = [f"# Scenario `{setup.scenario}` ({setup.configuration} configuration)", ""]
    if setup.command:
        lines += ["```", setup.command, "```", ""]
    lines += [f"Options: {opts or 'defaults'}. Overrides given (`--set`): {given}.", "",
              "| run | what | overrides applied | start values that differ from the FMUs' "
              "defaults |", "|---|---|---|---|"]
    lines += [f"| {name} | {r.label} | {_assignments(r.overrides)} | "
              f"{_assignments(r.start_values)} |" for name, r in setup.runs.items()]
    return lines + ["", "## Metrics (SI units)", ""]


def table_markdown(runs: dict[str, dict], setup: ScenarioSetup | None = None) -> str:
    """``metrics.md``: what was run (given ``setup``), then one row per run over the
    :data:`COLUMNS` some run has, then a "% vs" row for each pair of :data:`COMPARISONS`
    in the table."""
    cols = [c for c in COLUMNS if any(c.key in m for m in runs.values())]
    lines = setup_markdown(setup) if setup is not None else []
    lines += ["| run | " + " | ".join(f"{c.key} ({c.unit})" for c in cols) + " |",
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


# -- the field's figures: ISO 2631-1 comfort, road holding, travel ----------------------------
class Weighting(NamedTuple):
    """Parameters of an ISO 2631-1:1997 Annex A frequency weighting (Table A.2; the same in
    ISO 8041:2005): band-limiting high-pass f1 and low-pass f2 (second-order Butterworth,
    Q1 = Q2 = 1/sqrt 2), acceleration-velocity transition (f3, f4, Q4), upward step
    (f5, Q5, f6, Q6) and gain K [Hz, 1]."""

    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float
    q5: float
    f6: float
    q6: float
    k: float


# W_k, vertical whole-body vibration (ISO 2631-1:1997 Table A.2).
WK = Weighting(f1=0.4, f2=100.0, f3=12.5, f4=12.5, q4=0.63, f5=2.37, q5=0.91, f6=3.35,
               q6=0.91, k=1.0)
_Q_BUTTER = 1.0 / np.sqrt(2.0)


def weighting_sections(w: Weighting = WK) -> list[tuple[tuple, tuple, float]]:
    """The analog weighting as second-order sections ``(b, a, f_warp)``: H_i(s) =
    (b0 s^2 + b1 s + b2) / (a0 s^2 + a1 s + a2) (ISO 2631-1 eq. A.1-A.4: high-pass H_h,
    low-pass H_l, transition H_t, upward step H_s), f_warp the frequency [Hz] at which its
    digital form is matched exactly (:func:`digital_sections`). The product times K is
    H(s)."""
    w1, w2, w3, w4, w5, w6 = (2.0 * np.pi * f for f in (w.f1, w.f2, w.f3, w.f4, w.f5, w.f6))
    return [((1.0, 0.0, 0.0), (1.0, w1 / _Q_BUTTER, w1 * w1), w.f1),  # s^2 / (...)
            ((0.0, 0.0, w2 * w2), (1.0, w2 / _Q_BUTTER, w2 * w2), w.f2),
            ((0.0, w4 * w4 / w3, w4 * w4), (1.0, w4 / w.q4, w4 * w4), w.f4),
            ((1.0, w5 / w.q5, w5 * w5), (1.0, w6 / w.q6, w6 * w6), np.sqrt(w.f5 * w.f6))]


def analog_weighting(f, w: Weighting = WK) -> np.ndarray:
    """|H(j 2 pi f)| of the analog weighting (ISO 2631-1 Annex A)."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    h = np.full(s.shape, w.k, dtype=complex)
    for b, a, _ in weighting_sections(w):
        h *= np.polyval(b, s) / np.polyval(a, s)
    return np.abs(h)


def digital_sections(fs: float, w: Weighting = WK) -> list[tuple[np.ndarray, np.ndarray]]:
    """The weighting at sampling rate ``fs`` [Hz]: each analog section by the bilinear
    transform prewarped at its f_warp (s = c (1 - 1/z) / (1 + 1/z), c = w_warp / tan(w_warp
    / (2 fs))), as (b, a) of b0 + b1/z + b2/z^2 over 1 + a1/z + a2/z^2. The band-limiting
    low-pass is left out where f2 is not below 0.45 fs: the samples hold nothing above
    fs / 2 to limit (a 100 Hz record leaves the weighting from 45 Hz up unapplied)."""
    if not (np.isfinite(fs) and fs > 0.0):
        raise ValueError(f"sampling rate fs = {fs!r} is not allowed: must be finite and > 0 Hz")
    out = []
    for b, a, f_warp in weighting_sections(w):
        if f_warp >= 0.45 * fs:
            if f_warp == w.f2:
                continue
            raise ValueError(f"sampling rate fs = {fs!r} Hz is not allowed for the weighting: "
                             f"must be above {f_warp / 0.45:.4g} Hz")
        ww = 2.0 * np.pi * f_warp
        c = ww / np.tan(ww / (2.0 * fs))

        bz, az = _z_poly(b, c), _z_poly(a, c)
        out.append((bz / az[0], az / az[0]))
    return out


def _z_poly(p, c: float) -> np.ndarray:
    """p0 s^2 + p1 s + p2 at s = c (1 - 1/z) / (1 + 1/z), times (1 + 1/z)^2: in 1/z."""
    return np.array([p[0] * c * c + p[1] * c + p[2], 2.0 * (p[2] - p[0] * c * c),
                     p[0] * c * c - p[1] * c + p[2]])


def digital_weighting(f, fs: float, w: Weighting = WK) -> np.ndarray:
    """|H(e^(j 2 pi f / fs))| of :func:`digital_sections` (what :func:`weighted` applies)."""
    zi = np.exp(-2j * np.pi * np.asarray(f, dtype=float) / fs)  # 1 / z
    h = np.full(zi.shape, w.k, dtype=complex)
    for b, a in digital_sections(fs, w):
        h *= (b[0] + b[1] * zi + b[2] * zi * zi) / (a[0] + a[1] * zi + a[2] * zi * zi)
    return np.abs(h)


def weighted(x, fs: float, w: Weighting = WK) -> np.ndarray:
    """The samples ``x`` (evenly spaced at ``fs``) through the digital weighting, from rest
    (direct form II transposed, one section after the other)."""
    return _through(x, digital_sections(fs, w), w.k)


def _through(x, sections: list[tuple[np.ndarray, np.ndarray]], k: float) -> np.ndarray:
    """``x`` through the second-order ``sections``, then the gain ``k``."""
    y = np.asarray(x, dtype=float).copy()
    for b, a in sections:
        b0, b1, b2 = (float(v) for v in b)
        a1, a2 = float(a[1]), float(a[2])
        s1 = s2 = 0.0
        out = np.empty_like(y)
        for i, xi in enumerate(y.tolist()):
            yi = b0 * xi + s1
            s1 = b1 * xi - a1 * yi + s2
            s2 = b2 * xi - a2 * yi
            out[i] = yi
        y = out
    return k * y


def _uniform(t, x) -> tuple[np.ndarray, float]:
    """``x(t)`` on an even grid: as recorded when it is one (steps equal within 1e-6 of the
    step), else linearly interpolated at the median recorded step (the variable-step
    master's records: its dense phases are not resampled finer than the typical step)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    dt = np.diff(t)
    h = float(np.median(dt))
    if np.all(np.abs(dt - h) <= 1e-6 * h):
        return x, 1.0 / h
    grid = np.arange(t[0], t[-1] + 0.5 * h, h)
    return np.interp(grid, t, x), 1.0 / h


def wk_rms(t, zs_ddot, w: Weighting = WK) -> float | None:
    """ISO 2631-1 frequency-weighted RMS acceleration a_w (eq. 1) of the body acceleration
    over the whole run, W_k (vertical) by default; None for fewer than 3 samples, and for a
    record too coarse for the weighting (below 27.8 Hz for W_k, e.g. a variable-step run
    recorded at its 64 ms steps): it cannot hold the 4-8 Hz band the weighting stresses."""
    t = np.asarray(t, dtype=float)
    if len(t) < 3 or not t[-1] > t[0]:
        return None
    x, fs = _uniform(t, zs_ddot)
    try:
        sections = digital_sections(fs, w)
    except ValueError:
        return None
    return float(np.sqrt(np.mean(np.square(_through(x, sections, w.k)))))


def field_metrics(t, zs_ddot, F_tire, zdef, *, static_load: float | None = None,
                  travel_limit: float = TRAVEL_LIMIT) -> dict[str, float | None]:
    """The figures a suspension engineer compares controllers with:

    * ``wk_rms_zs_ddot``: ISO 2631-1 W_k-weighted RMS body acceleration [m/s^2] (comfort);
    * ``rms_tyre_load``: RMS dynamic tyre force over the static load, default (ms + mus) g
      of Table 1 (road holding; 1 would mean the tyre leaves the road on average);
    * ``travel_used``: peak |zdef| over ``travel_limit`` (default TRAVEL_LIMIT = 80 mm
      either side; above 1 the suspension would hit its bump stops)."""
    if static_load is None:
        from .core.model import TABLE1

        static_load = (TABLE1.ms + TABLE1.mus) * GRAVITY
    for name, v in (("static_load", static_load), ("travel_limit", travel_limit)):
        if not (np.isfinite(v) and v > 0.0):
            raise ValueError(f"{name} = {v!r} is not allowed: must be finite and > 0")
    return {"wk_rms_zs_ddot": wk_rms(t, zs_ddot),
            "rms_tyre_load": rms(t, F_tire) / float(static_load),
            "travel_used": float(np.max(np.abs(zdef))) / float(travel_limit)}
