"""Which figures each scenario draws (the bump ones in the style of the paper's Fig. 5-8).

Every title, label and "true alpha" line comes from the runs themselves: the labels and
the road and fault in words from their instances' start values after any ``--set``
(:mod:`master.scenarios.labels`), the true alpha from the recorded ``fault.alpha``. A
figure names the paper's figure it reproduces only when no run was changed by ``--set``.
"""

from __future__ import annotations

from pathlib import Path

from ..engine.results import Result
from ..scenarios import Run, labels
from .comparison import comparison_figure, style
from .plots import plot_signals


def _pick(done: list[tuple[Run, Result]], names: list[str]) -> list[tuple[str, Result, str]]:
    by = {r.name: (r, res) for r, res in done}
    return [(by[n][0].label, by[n][1], n) for n in names if n in by]


def _run(done: list[tuple[Run, Result]], name: str) -> Run | None:
    return next((r for r, _ in done if r.name == name), None)


def _plot(runs, signals, path, title):
    styles = {label: style(name) for label, _, name in runs}
    return plot_signals([(label, res) for label, res, _ in runs], signals, path, title, styles)


def _paper(done, number: int) -> str:
    """`` (Fig. N)`` where the runs are the paper's (no ``--set`` changed them)."""
    return "" if any(r.overrides for r, _ in done) else f" (Fig. {number})"


def _fault(done, name: str) -> str:
    run = _run(done, name)
    return labels.fault_title(run.system) if run else ""


def _upper(text: str) -> str:
    return text[:1].upper() + text[1:]


def _true_alpha(ax, run: Run, res: Result) -> None:
    """The true alpha(t) as recorded (a constant line when it was not) and the band
    alpha_hat counts as settled in."""
    import numpy as np

    from fmus.metrics import ALPHA_BAND

    t = res["time"]
    alpha = res["fault.alpha"] if "fault.alpha" in res.names else np.full_like(t, run.alpha)
    ax.plot(t, alpha, "k--", lw=1, label="true alpha")
    ax.fill_between(t, alpha - ALPHA_BAND, alpha + ALPHA_BAND, color="0.88", zorder=0, lw=0,
                    label=f"settled: within {ALPHA_BAND:g} of the true alpha")


def _alpha_figure(done, out: Path) -> Path:
    from .plots import legend_below, plt, save

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.0), sharey=True)
    for ax, suffix in zip(axes, ("", "_healthy")):
        # nominal wide and pale under a narrow FTC line: both stay visible where they agree
        for label, res, name in _pick(done, [f"nominal{suffix}", f"ftc{suffix}"]):
            kw = style(name)
            if name.startswith("nominal"):
                kw.update(lw=3.0, alpha=0.45)
            ax.plot(res["time"], res["estimator.alpha_hat"],
                    label=label.split(",")[0] + " (alpha_hat)", **kw)
        for _, res, name in _pick(done, [f"ftc{suffix}"]):
            _true_alpha(ax, _run(done, name), res)
            ax.set_title(_fault(done, name) + (_paper(done, 5) if not suffix else ""))
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("damper efficiency alpha (1)")
    fig.suptitle(f"Estimated damper efficiency alpha_hat over the "
                 f"{labels.road_text(done[0][0].system)}")
    legend_below(fig, axes, ncol=2)
    return save(fig, out / "fig5_alpha_hat.png")


def _windows(t, x, width: float):
    """Per window of ``width`` seconds: centre time, mean, 5th and 95th percentile of x."""
    import numpy as np

    n = max(1, int(round(width / float(np.median(np.diff(t))))))
    m = (len(t) // n) * n
    tw = t[:m].reshape(-1, n).mean(axis=1)
    xw = np.asarray(x[:m]).reshape(-1, n)
    return tw, xw.mean(axis=1), np.percentile(xw, 5, axis=1), np.percentile(xw, 95, axis=1)


def _rough_figure(done, out: Path, width: float = 1.0) -> Path:
    """The long random-road run: a 600 s trace sampled every 10 ms is a solid band, so
    every panel shows per-second statistics (mean and 5-95 % range, RMS for the body
    acceleration) against the true alpha(t)."""
    import numpy as np

    from .plots import legend_below, plt, save

    (run, res), = done[:1]
    t = res["time"]
    fig, axes = plt.subplots(4, 1, figsize=(9, 9.5), sharex=True)
    ax = axes[0]
    tw, mean, lo, hi = _windows(t, res["estimator.alpha_hat"], width)
    ax.fill_between(tw, lo, hi, color="tab:red", alpha=0.25, lw=0,
                    label=f"alpha_hat, 5-95 % range per {width:g} s")
    ax.plot(tw, mean, color="tab:red", lw=1.2, label=f"alpha_hat, mean per {width:g} s")
    ax.plot(t, res["fault.alpha"], "k--", lw=1.0, label="true alpha")
    ax.set_ylabel("damper efficiency (1)")
    ax.set_ylim(-0.05, 1.1)
    for ax, column, ylabel in ((axes[1], "plant.zdef", "zdef (m)"),
                               (axes[2], "plant.F_sa", "F_sa (N)")):
        tw, mean, lo, hi = _windows(t, res[column], width)
        ax.fill_between(tw, lo, hi, color="tab:blue", alpha=0.3, lw=0,
                        label=f"5-95 % range per {width:g} s")
        ax.set_ylabel(ylabel)
    ax = axes[3]
    tw, msq, _, _ = _windows(t, np.asarray(res["plant.zs_ddot"]) ** 2, width)
    ax.plot(tw, np.sqrt(msq), color="tab:blue", lw=1.0, label=f"RMS per {width:g} s")
    ax.set_ylabel("RMS zs_ddot (m/s²)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(run.label or run.name)
    legend_below(fig, axes, ncol=2)
    return save(fig, out / "rough.png")


def _bump_figures(done, out: Path) -> list[Path]:
    main = _pick(done, ["nominal", "ftc"])
    with_passive = _pick(done, ["nominal", "ftc", "passive_c0", "passive_cmin"])
    healthy = _pick(done, ["nominal_healthy", "ftc_healthy", "passive_c0_healthy"])
    road = labels.road_text(done[0][0].system)
    leak = _fault(done, "ftc") or _fault(done, "nominal")
    return [
        _alpha_figure(done, out),
        comparison_figure(with_passive, "plant.zs", "zs (m)", "m", out / "fig6_zs.png",
                          f"Sprung mass motion, {road}, {leak}{_paper(done, 6)}", road=True),
        comparison_figure(with_passive, "plant.zus", "zus (m)", "m", out / "fig7_zus.png",
                          f"Unsprung mass motion, {road}, {leak}{_paper(done, 7)}", road=True),
        comparison_figure(with_passive, "plant.zdef", "zdef (m)", "m", out / "fig8_zdef.png",
                          f"Suspension deflection, {road}, {leak}{_paper(done, 8)}"),
        _plot(main, [("controller.rho", "rho (1)"), ("controller.eps", "eps (N)")],
              out / "scheduling.png", f"Scheduling parameter and distance to the domain, "
              f"{road}, {leak}"),
        _plot(main, [("controller.F_req", "F_req requested (N)"),
                     ("plant.F_sa", "F_sa delivered (N)"),
                     ("plant.zs_ddot", "zs_ddot (m/s²)")],
              out / "forces.png", f"Requested and delivered damper force, {road}, {leak}"),
        _plot(healthy, [("plant.zs", "zs (m)"), ("plant.zdef", "zdef (m)"),
                        ("plant.zs_ddot", "zs_ddot (m/s²)")],
              out / "healthy.png", f"{_upper(_fault(done, 'ftc_healthy'))}, {road}"),
    ]


def scenario_figures(scenario: str, done: list[tuple[Run, Result]], out: Path) -> list[Path]:
    runs = [(r.label or r.name, res) for r, res in done]
    if scenario == "passive":
        return [plot_signals(
            runs,
            [("plant.zs", "zs (m)"), ("plant.zus", "zus (m)"), ("plant.zdef", "zdef (m)")],
            out / "passive.png",
            f"Passive c_min damper over the {labels.road_text(done[0][0].system)}")]
    if scenario in ("bump", "bump_realistic"):  # the same runs, paper or realistic
        return _bump_figures(done, out)
    if scenario in ("rough", "rough_realistic"):
        return [_rough_figure(done, out)]
    raise KeyError(f"no figures defined for scenario {scenario!r}")
