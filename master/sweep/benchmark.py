"""The benchmark section of ``summary.md``: every law, with and without FTC, against
passive c0, and the comfort / road-holding Pareto figure per road type.

Per point (a road, speed, seed, fault), each law's run is compared with the healthy passive
c0 car on the same road (the reference of J, docs/results.md "Performance index J"; on a faulty
point, the c0 run of the healthy point with the same road): the performance index J
(:func:`fmus.metrics.performance_index`, 1 is c0) and the relative change of each field
metric. Medians and the worst (largest) value over the healthy (alpha = 1 throughout) and
the faulty points.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

from fmus.core.baseline_laws import LAWS
from fmus.metrics import performance_index, relative_change

from ..app.plots import plt
from .spec import Spec

REF = "passive-c0"
# (label, the law's mode, the same law with FTC)
LAW_PAIRS = (("LPV", "nominal", "ftc"),
             *((name, name, f"{name}-ftc") for name in LAWS.values()))
# (peak |zdef| is travel_used times the travel limit: its changes are travel_used's)
METRICS = ("J", "wk_rms_zs_ddot", "rms_tyre_load", "travel_used", "rms_zs_ddot")
NO_HARM = 1.005  # J with FTC at most this times the same law's without it


def applies(rows: list[dict]) -> bool:
    """A benchmark table: a baseline law and passive c0 among the modes."""
    modes = {r.get("mode") for r in rows}
    return REF in modes and any(m in modes for _, m, _ in LAW_PAIRS[1:])


def _road(r: dict) -> tuple:
    """What a run's road is: its start values but the fault's, and its stop time."""
    params = {k: v for k, v in json.loads(r["params"]).items() if not k.startswith("fault.")}
    return r.get("stop"), json.dumps(params, sort_keys=True)


def _points(rows: list[dict], faulty_of) -> list[tuple[dict[str, dict], bool]]:
    """(runs of a point by mode, the point is faulty). The reference ``REF`` of every point
    is the healthy passive c0 car on the same road (J's definition): for a faulty point the
    c0 run of the healthy point with the same road; points without one are left out."""
    by: dict[int, dict[str, dict]] = {}
    for r in rows:
        if r.get("status") == "ok":
            by.setdefault(r["point"], {})[r["mode"]] = r
    healthy = {_road(m[REF]): m[REF] for m in by.values()
               if REF in m and not faulty_of(m[REF])}
    out = []
    for m in by.values():
        if REF in m and _road(m[REF]) in healthy:
            faulty = faulty_of(m[REF])
            out.append(({**m, REF: healthy[_road(m[REF])]}, faulty))
    return out


def value(modes: dict[str, dict], mode: str, metric: str) -> float | None:
    """J of ``mode`` at a point, or the % change of ``metric`` against c0."""
    run, ref = modes.get(mode), modes[REF]
    if run is None:
        return None
    if metric == "J":
        try:
            return performance_index(run, ref)["J"]
        except (KeyError, TypeError, ValueError):
            return None
    return relative_change(run.get(metric), ref.get(metric))


def _stat(vals: list[float], fmt: str) -> str:
    if not vals:
        return "-"
    return f"{format(statistics.median(vals), fmt)} / {format(max(vals), fmt)}"


def metric_table(points, metric: str) -> list[str]:
    """Rows: laws; columns: healthy and faulty points, law alone and with FTC (median /
    worst)."""
    fmt = ".3f" if metric == "J" else "+.1f"
    unit = "J (1 = passive c0)" if metric == "J" else f"{metric}: % change vs passive c0"
    head = ("law", "healthy", "healthy + FTC", "faulty", "faulty + FTC")
    lines = [f"**{unit}**, median / worst over the points", "",
             "| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for label, nominal, ftc in LAW_PAIRS:
        cells = []
        for faulty in (False, True):
            for mode in (nominal, ftc):
                vals = [v for m, f in points if f == faulty
                        for v in [value(m, mode, metric)] if v is not None]
                cells.append(_stat(vals, fmt))
        if any(c != "-" for c in cells):
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines + [""]


def ftc_harm(points) -> list[str]:
    """What FTC adds to each law on the faulty points: J with / J without."""
    lines = ["**What FTC adds** (faulty points): J of the law with FTC over J of the same "
             f"law without, median and worst; points above {NO_HARM}", "",
             "| law | median | worst | points above | points |", "|---|---|---|---|---|"]
    for label, nominal, ftc in LAW_PAIRS:
        ratios = [a / b for m, f in points if f
                  for a, b in [(value(m, ftc, "J"), value(m, nominal, "J"))]
                  if a is not None and b]
        if ratios:
            lines.append(f"| {label} | {statistics.median(ratios):.4f} | {max(ratios):.4f} | "
                         f"{sum(r > NO_HARM for r in ratios)} | {len(ratios)} |")
    return lines + [""]


def best_counts(points) -> list[str]:
    """On how many faulty points each mode has the lowest J of all causal laws."""
    modes = [m for _, a, b in LAW_PAIRS for m in (a, b)]
    wins: dict[str, int] = {}
    n = 0
    for m, f in points:
        js = {mode: value(m, mode, "J") for mode in modes}
        js = {k: v for k, v in js.items() if v is not None}
        if f and js:
            n += 1
            best = min(js, key=js.get)
            wins[best] = wins.get(best, 0) + 1
    if not n:
        return []
    order = sorted(wins.items(), key=lambda kv: -kv[1])
    return ([f"**Best J of all causal laws**, faulty points ({n}): "
             + ", ".join(f"{k} {v}" for k, v in order), ""])


def front(cloud: dict[str, tuple[float, float]]) -> set[str]:
    """The modes no other mode beats on both coordinates (lower is better)."""
    return {k for k, (x, y) in cloud.items()
            if not any(x2 <= x and y2 <= y and (x2, y2) != (x, y)
                       for k2, (x2, y2) in cloud.items() if k2 != k)}


def pareto(points, title: str, path: Path) -> list[str]:
    """Median W_k comfort and tyre-load changes vs c0 per mode, healthy and faulty panels,
    the front marked; returns the markdown lines naming the front."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    lines = []
    for ax, faulty in zip(axes, (False, True)):
        cloud = {}
        for _, nominal, ftc in LAW_PAIRS:
            for mode in (nominal, ftc):
                xs = [v for m, f in points if f == faulty
                      for v in [value(m, mode, "wk_rms_zs_ddot")] if v is not None]
                ys = [v for m, f in points if f == faulty
                      for v in [value(m, mode, "rms_tyre_load")] if v is not None]
                if xs and ys:
                    cloud[mode] = (statistics.median(xs), statistics.median(ys))
        best = front(cloud)
        for mode, (x, y) in cloud.items():
            lpv = mode in ("ftc", "nominal")
            ax.scatter([x], [y], marker="*" if lpv else ("s" if mode.endswith("ftc") else "o"),
                       s=120 if lpv else 40, color="C3" if mode in best else "C0")
            ax.annotate(mode, (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.axhline(0, color="0.7", lw=0.8)
        ax.axvline(0, color="0.7", lw=0.8)
        ax.set_xlabel("W_k RMS body acceleration vs passive c0 (%)")
        ax.set_ylabel("RMS dynamic tyre load vs passive c0 (%)")
        ax.set_title(("faulty" if faulty else "healthy") + " points (medians)")
        if cloud:
            lines.append(f"- {'faulty' if faulty else 'healthy'}: Pareto front "
                         + ", ".join(sorted(best)))
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return lines


def section(rows: list[dict], spec: Spec, out: Path, faulty_of) -> list[str]:
    """The markdown of the benchmark, its figures under ``out/figures``."""
    points = _points(rows, faulty_of)
    n_all = len({r["point"] for r in rows if r.get("status") == "ok"})
    lines = ["## Benchmark: every law against passive c0", ""]
    if len(points) < n_all:
        lines += [f"{n_all - len(points)} of {n_all} points are left out: no healthy point "
                  f"with the same road ran `{REF}` (J's reference; add a block with fault "
                  "= healthy and that mode for each road).", ""]
    if not points:
        return lines
    lines += ["Per point, each run against the healthy passive c0 car on the same road (J's "
              "reference); healthy: alpha = 1 throughout, faulty: alpha < 1 at some time. "
              "Worst is the largest value (every metric here: lower is better).", ""]
    for metric in METRICS:
        lines += metric_table(points, metric)
    lines += ftc_harm(points) + best_counts(points)
    road = "road" if "road" in spec.axes else None
    groups: dict[str, list] = {}
    for m, f in points:
        groups.setdefault(str(m[REF].get(road)) if road else "all", []).append((m, f))
    lines += ["### Comfort against road holding, per road type", ""]
    for name, pts in groups.items():
        slug = "".join(c if c.isalnum() else "_" for c in name)
        path = out / "figures" / f"pareto_{slug}.png"
        lines += [f"**{name}**", ""] + pareto(pts, f"{spec.name}: {name}", path)
        lines += ["", f"![pareto {name}]({path.relative_to(out)})", ""]
    return lines
