"""``DIR/summary.md`` and the heatmaps of a sweep's table.

For each group (a combination of the ``[report] group`` axes, e.g. configuration and road
type), over the two main axes ``x`` and ``y``: the relative change of each metric of FTC
against LPV nominal and against passive c0, 100 (m_ftc - m_ref) / |m_ref| per point (both
runs of a point ok), averaged over the other axes (e.g. road seeds); and the FTC run's
alpha_hat tracking error. Negative changes: FTC is better.
"""

from __future__ import annotations

import json
import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path

from fmus.core import fault
from fmus.metrics import relative_change
from fmus.slaves.fault_profile import VARIABLES as FAULT_VARIABLES

from ..engine import results as results_io
from .spec import Spec

SUMMARY = "summary.md"
FIGURES = "figures"
COMPARISONS = (("ftc", "nominal"), ("ftc", "passive-c0"))
TRACKING = ("alpha_hat_mae", "alpha_hat_detect_time", "alpha_hat_false_alarm")
_FAULT_DEFAULTS = {v.name: v.start for v in FAULT_VARIABLES if v.causality == "parameter"}


def alpha_min(params: dict, stop: float) -> float:
    """The smallest true alpha(t) on [0, stop] of a run's FaultProfile settings."""
    a = dict(_FAULT_DEFAULTS)
    a.update({k.removeprefix("fault."): v for k, v in params.items() if k.startswith("fault.")})
    args = (int(a["shape"]), a["alpha0"], a["alpha1"], a["t0"], a["t1"], a["period"])
    if args[0] == fault.CONSTANT or args[3] >= stop:
        return float(args[1])
    if args[0] == fault.RAMP:
        return float(min(args[1], fault.alpha_at(stop, *args)))
    return float(min(args[1], args[2]))


@dataclass
class Grid:
    """Cells ``(x label, y label) -> mean`` over the points of one group."""

    xs: list
    ys: list
    cells: dict = field(default_factory=dict)

    def add(self, x, y, value: float | None) -> None:
        if value is not None and math.isfinite(value):
            self.cells.setdefault((x, y), []).append(value)

    def mean(self, x, y) -> float | None:
        v = self.cells.get((x, y))
        return statistics.fmean(v) if v else None


def _order(values) -> list:
    return list(dict.fromkeys(values))


def groups(rows: list[dict], spec: Spec) -> dict[tuple, list[dict]]:
    """Rows of this spec's axes by group (in point order)."""
    out: dict[tuple, list[dict]] = {}
    for r in sorted(rows, key=lambda r: r.get("point", -1)):
        out.setdefault(tuple(r.get(g) for g in spec.report.group), []).append(r)
    return out


def comparison(rows: list[dict], spec: Spec, mode: str, ref: str, metric: str) -> Grid:
    """FTC (``mode``) vs ``ref`` on ``metric`` over the report's x and y axes."""
    x, y = spec.report.x, spec.report.y
    by_point: dict[int, dict[str, dict]] = {}
    for r in rows:
        if r.get("status") == "ok":
            by_point.setdefault(r["point"], {})[r["mode"]] = r
    grid = Grid(_order(r.get(x) for r in rows), _order(r.get(y) for r in rows))
    for modes in by_point.values():
        if mode in modes and ref in modes:
            a = modes[mode]
            grid.add(a.get(x), a.get(y), relative_change(a.get(metric), modes[ref].get(metric)))
    return grid


def values(rows: list[dict], spec: Spec, mode: str, metric: str) -> Grid:
    x, y = spec.report.x, spec.report.y
    grid = Grid(_order(r.get(x) for r in rows), _order(r.get(y) for r in rows))
    for r in rows:
        if r.get("status") == "ok" and r.get("mode") == mode:
            grid.add(r.get(x), r.get(y), r.get(metric))
    return grid


def _fmt(v, digits: str = "+.1f") -> str:
    return "-" if v is None else format(v, digits)


def _md_grid(title: str, grid: Grid, spec: Spec, digits: str) -> list[str]:
    lines = [f"**{title}** (rows {spec.report.y}, columns {spec.report.x})", "",
             f"| {spec.report.y} \\ {spec.report.x} | " + " | ".join(map(str, grid.xs)) + " |",
             "|---" * (len(grid.xs) + 1) + "|"]
    for yv in grid.ys:
        lines.append(f"| {yv} | " + " | ".join(_fmt(grid.mean(xv, yv), digits)
                                                for xv in grid.xs) + " |")
    return lines + [""]


def _by_point(rows: list[dict]) -> dict[int, dict[str, dict]]:
    out: dict[int, dict[str, dict]] = {}
    for r in rows:
        if r.get("status") == "ok":
            out.setdefault(r["point"], {})[r["mode"]] = r
    return out


def _faulty(r: dict, below: float = 1.0) -> bool:
    return alpha_min(json.loads(r["params"]), r["stop"]) < below


def changes(rows: list[dict], mode: str, ref: str, metric: str, faulty: bool) -> list[float]:
    """Per point, the % change of ``metric`` of ``mode`` against ``ref``, over the faulty
    (alpha < 1 at some time) or the healthy points."""
    out = []
    for modes in _by_point(rows).values():
        if mode in modes and ref in modes and _faulty(modes[mode]) == faulty:
            c = relative_change(modes[mode].get(metric), modes[ref].get(metric))
            if c is not None:
                out.append(c)
    return out


def headline(rows: list[dict], spec: Spec) -> list[str]:
    """The summary's first lines: FTC against nominal and passive c0 on the first report
    metric, split by faulty / healthy points, and the estimator's tracking."""
    metric = spec.report.metrics[0]
    out = []
    for mode, ref in COMPARISONS:
        for faulty in (True, False):
            c = changes(rows, mode, ref, metric, faulty)
            if c:
                out.append(f"- {mode} vs {ref}, {metric}, {'faulty' if faulty else 'healthy'} "
                           f"points: median {statistics.median(c):+.1f} % (min {min(c):+.1f}, "
                           f"max {max(c):+.1f}); {mode} better on {sum(x < 0 for x in c)} "
                           f"of {len(c)}")
    ftc = [r for r in rows if r.get("status") == "ok" and r.get("mode") == "ftc"]
    mae = [r["alpha_hat_mae"] for r in ftc if r.get("alpha_hat_mae") is not None]
    if mae:
        faulty = [r for r in ftc if _faulty(r, 0.9)]
        detected = [r for r in faulty if r.get("alpha_hat_detect_time") is not None]
        alarms = [r["alpha_hat_false_alarm"] for r in ftc
                  if r.get("alpha_hat_false_alarm") is not None]
        line = (f"- alpha_hat (ftc runs): mean |alpha_hat - alpha| over the second half of "
                f"the run, median {statistics.median(mae):.3f} (max {max(mae):.3f}); faults "
                f"below 0.9 detected in {len(detected)} of {len(faulty)} runs")
        if detected:
            line += (", median delay "
                     f"{statistics.median(r['alpha_hat_detect_time'] for r in detected):.2f} s")
        if alarms:
            line += (f"; healthy time with alpha_hat < 0.9: median "
                     f"{100 * statistics.median(alarms):.1f} %, max {100 * max(alarms):.1f} %")
        out.append(line)
    return out


def group_table(grouped: dict[tuple, list[dict]], spec: Spec) -> list[str]:
    """One line per group: median % changes of the report metrics, FTC against nominal
    and passive c0 on the faulty points, and the FTC runs' median tracking error."""
    cols = [(mode, ref, m) for mode, ref in COMPARISONS for m in spec.report.metrics]
    head = ["group"] + [f"{mode} vs {ref}: {m}" for mode, ref, m in cols] + [
        "alpha_hat MAE (ftc)"]
    lines = ["Median relative change (%) over the faulty points of each group, and the "
             "median alpha_hat tracking error of its FTC runs:", "",
             "| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for key, rs in grouped.items():
        cells = []
        for mode, ref, m in cols:
            c = changes(rs, mode, ref, m, True)
            cells.append(f"{statistics.median(c):+.1f}" if c else "-")
        mae = [r["alpha_hat_mae"] for r in rs if r.get("status") == "ok"
               and r.get("mode") == "ftc" and r.get("alpha_hat_mae") is not None]
        cells.append(f"{statistics.median(mae):.3f}" if mae else "-")
        lines.append(f"| {_label(key, spec)} | " + " | ".join(cells) + " |")
    return lines + [""]


def _label(key: tuple, spec: Spec) -> str:
    return ", ".join(f"{g} {v}" for g, v in zip(spec.report.group, key)) or "all points"


def write(out: Path, spec: Spec, rows: list[dict], metrics: list[str], wall: float) -> Path:
    """Write ``summary.md``, ``figures/*.png`` and ``summary.png`` from ``rows``, those of
    ``spec`` (the table may hold other specs' rows: their point numbers mean other
    points); returns the summary."""
    from . import heatmaps

    out = Path(out)
    mine = [r for r in rows if r.get("point") is not None and "params" in r]
    ok = sum(r.get("status") == "ok" for r in mine)
    run_time = sum(r.get("wall_time") or 0.0 for r in mine)
    lines = [f"# Sweep {spec.name}", "",
             f"Spec `{spec.path}`; {len(mine)} runs of this spec in the table, {ok} ok, "
             f"{len(mine) - ok} failed; this command {wall:.0f} s wall, the runs "
             f"{run_time:.0f} s in all (sum of their wall times); FMUs "
             f"{(mine[0].get('fmu_digest') or '')[:12] if mine else '-'}.", "",
             "Relative changes are 100 (m_ftc - m_ref) / |m_ref| per point, averaged over "
             "the axes not shown; negative: FTC is better. alpha_hat MAE: mean |alpha_hat "
             "- alpha| over the second half of each run.", "", "## Headline", "",
             *(headline(mine, spec) or ["- no comparable runs"]), ""]
    grouped = groups(mine, spec)
    if grouped:  # a symlink planted at figures/ is removed, never followed
        results_io.real_folder(out / FIGURES)
    if len(grouped) > 1:
        lines += group_table(grouped, spec)
    figures = []
    for key, rs in grouped.items():
        label = _label(key, spec)
        lines += [f"## {label}", ""]
        panels = []
        for mode, ref in COMPARISONS:
            for metric in spec.report.metrics:
                if metric not in metrics:
                    continue
                grid = comparison(rs, spec, mode, ref, metric)
                if grid.cells:
                    title = f"{mode} vs {ref}: {metric} (%)"
                    lines += _md_grid(title, grid, spec, "+.1f")
                    panels.append((title, grid, True))
        for metric in TRACKING:
            grid = values(rs, spec, "ftc", metric)
            if grid.cells:
                title = f"ftc: {metric}"
                lines += _md_grid(title, grid, spec, ".3g")
                panels.append((title, grid, False))
        if panels:
            name = "heatmap_" + "_".join(str(k) for k in key) if key else "heatmap"
            path = out / FIGURES / (_slug(name) + ".png")
            heatmaps.draw(panels, spec, path, label)
            figures.append((label, panels[0], path))
            lines += [f"![{label}]({path.relative_to(out)})", ""]
    if figures:
        heatmaps.overview([(label, panel) for label, panel, _ in figures], spec,
                          out / "summary.png", f"sweep {spec.name}: {figures[0][1][0]}")
        lines[1:1] = ["", "![summary](summary.png)"]
    from . import benchmark

    if benchmark.applies(mine):
        lines += benchmark.section(mine, spec, out, _faulty)
    failed = [r for r in mine if r.get("status") != "ok"]
    if failed:
        lines += ["## Failed runs", ""]
        for r in failed[:50]:
            where = ", ".join(f"{n}={r.get(n)}" for n in spec.axes if r.get(n) is not None)
            lines.append(f"- point {r['point']} ({where}), {r['mode']}: {r['status']}")
        if len(failed) > 50:
            lines.append(f"- ... and {len(failed) - 50} more (column status of runs.parquet)")
        lines.append("")
    path = out / SUMMARY
    results_io.atomic_write(path, "\n".join(lines))
    return path


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)
