"""The bump's comparison figures (the paper's Fig. 6-8): every run of one signal over the
road, and under it the difference LPV-FTC - LPV nominal, which is a few per cent of the
signal and invisible on the common scale."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fmus.metrics import relative_change

from ..engine.results import Result

# The paper draws "LPV nominal without FTC" in blue and "LPV-FTC" in red.
STYLE = {"nominal": {"color": "tab:blue", "lw": 1.3}, "ftc": {"color": "tab:red", "lw": 1.3},
         "passive_c0": {"color": "0.45", "lw": 1.0, "ls": "--"},
         "passive_cmin": {"color": "0.7", "lw": 1.0, "ls": ":"}}
ROAD = "road.zr"


def style(name: str) -> dict:
    """The line style of a run (its healthy twin drawn alike)."""
    return dict(STYLE.get(name.removesuffix("_healthy"), {"lw": 1.2}))


def difference(a: Result, b: Result, column: str) -> tuple[np.ndarray, np.ndarray]:
    """``a - b`` of one column on ``a``'s time grid (``b`` interpolated: the adaptive
    master's grids differ from run to run)."""
    t = np.asarray(a["time"])
    return t, np.asarray(a[column]) - np.interp(t, b["time"], b[column])


def _peak_note(ftc: Result, nominal: Result, column: str, unit: str) -> str:
    pf, pn = float(np.max(np.abs(ftc[column]))), float(np.max(np.abs(nominal[column])))
    change = relative_change(pf, pn)
    pct = "" if change is None else f" ({change:+.2f} %)"
    var = column.partition(".")[2]
    return f"peak |{var}|: LPV-FTC {pf:.4g} {unit}, nominal {pn:.4g} {unit}{pct}"


def comparison_figure(runs: list[tuple[str, Result, str]], column: str, ylabel: str,
                      unit: str, path: Path, title: str, road: bool = False) -> Path:
    """``runs``: (label, result, run name). Top: every run (and the road height, if
    ``road``); bottom: LPV-FTC - LPV nominal, titled with both peaks, when both ran."""
    from .plots import legend_below, plt, save

    by = {name: res for _, res, name in runs}
    both = "ftc" in by and "nominal" in by
    fig, axes = plt.subplots(2 if both else 1, 1, figsize=(8, 6.2 if both else 4.2),
                             sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": (2.2, 1)} if both else None)
    ax = axes[0, 0]
    if road and runs and ROAD in runs[0][1].names:
        res = runs[0][1]
        ax.fill_between(res["time"], 0.0, res[ROAD], color="0.85", lw=0, label="road zr")
    for label, res, name in runs:
        if column in res.names:
            ax.plot(res["time"], res[column], label=label, **style(name))
    ax.set_ylabel(ylabel)
    if both:
        dax = axes[1, 0]
        t, d = difference(by["ftc"], by["nominal"], column)
        dax.axhline(0.0, color="0.5", lw=0.6)
        dax.plot(t, d, color="tab:purple", lw=1.1, label="difference LPV-FTC - LPV nominal")
        dax.set_ylabel(f"difference ({unit})")
        dax.set_title(_peak_note(by["ftc"], by["nominal"], column, unit), fontsize="small")
    for a in axes[:, 0]:
        a.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title)
    legend_below(fig, axes[:, 0], ncol=2)
    return save(fig, path)
