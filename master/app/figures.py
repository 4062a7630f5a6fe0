"""Which figures each scenario draws (the bump ones in the style of the paper's Fig. 5-8)."""

from __future__ import annotations

from pathlib import Path

from ..engine.results import Result
from ..scenarios import Run
from .plots import plot_signals

# The paper draws "LPV nominal without FTC" in blue and "LPV-FTC" in red.
_STYLE = {"nominal": {"color": "tab:blue", "lw": 1.3}, "ftc": {"color": "tab:red", "lw": 1.3},
          "passive_c0": {"color": "0.45", "lw": 1.0, "ls": "--"},
          "passive_cmin": {"color": "0.7", "lw": 1.0, "ls": ":"}}


def _pick(done: list[tuple[Run, Result]], names: list[str]) -> list[tuple[str, Result, str]]:
    by = {r.name: (r, res) for r, res in done}
    return [(by[n][0].label, by[n][1], n) for n in names if n in by]


def _plot(runs, signals, path, title):
    styles = {label: _STYLE.get(name.removesuffix("_healthy"), {}) for label, _, name in runs}
    return plot_signals([(label, res) for label, res, _ in runs], signals, path, title, styles)


def _alpha_figure(done, out: Path) -> Path:
    import numpy as np

    from .plots import legend_below, plt, save

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.0), sharey=True)
    for ax, suffix in zip(axes, ("", "_healthy")):
        # nominal wide and pale under a narrow FTC line: both stay visible where they agree
        for label, res, name in _pick(done, [f"nominal{suffix}", f"ftc{suffix}"]):
            style = dict(_STYLE[name.removesuffix(suffix) if suffix else name])
            if name.startswith("nominal"):
                style.update(lw=3.0, alpha=0.45)
            ax.plot(res["time"], res["estimator.alpha_hat"],
                    label=label.split(",")[0] + " (alpha_hat)", **style)
        runs = _pick(done, [f"ftc{suffix}"])
        if runs:
            alpha = [r.alpha for r, _ in done if r.name == f"ftc{suffix}"][0]
            t = runs[0][1]["time"]
            ax.plot(t, np.full_like(t, alpha), "k--", lw=1, label="true alpha")
            ax.axhspan(alpha - 0.05, alpha + 0.05, color="0.88", zorder=0,
                       label="settled: within 0.05 of the true alpha")
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("damper efficiency alpha (1)")
    axes[0].set_title("50 % oil leak, alpha = 0.5 (Fig. 5)")
    axes[1].set_title("healthy damper, alpha = 1")
    fig.suptitle("Estimated damper efficiency alpha_hat over the 3 cm bump at 30 km/h")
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


def scenario_figures(scenario: str, done: list[tuple[Run, Result]], out: Path) -> list[Path]:
    runs = [(r.label or r.name, res) for r, res in done]
    if scenario == "passive":
        return [plot_signals(
            runs,
            [("plant.zs", "zs (m)"), ("plant.zus", "zus (m)"), ("plant.zdef", "zdef (m)")],
            out / "passive.png", "Passive c_min damper over the 3 cm bump at 30 km/h")]
    if scenario in ("bump", "bump_realistic"):  # the same runs, paper or realistic
        main = _pick(done, ["nominal", "ftc"])
        with_passive = _pick(done, ["nominal", "ftc", "passive_c0", "passive_cmin"])
        healthy = _pick(done, ["nominal_healthy", "ftc_healthy", "passive_c0_healthy"])
        return [
            _alpha_figure(done, out),
            _plot(with_passive, [("plant.zs", "zs (m)")], out / "fig6_zs.png",
                  "Sprung mass motion, alpha = 0.5 (Fig. 6)"),
            _plot(with_passive, [("plant.zus", "zus (m)")], out / "fig7_zus.png",
                  "Unsprung mass motion, alpha = 0.5 (Fig. 7)"),
            _plot(with_passive, [("plant.zdef", "zdef (m)")], out / "fig8_zdef.png",
                  "Suspension deflection, alpha = 0.5 (Fig. 8)"),
            _plot(main, [("controller.rho", "rho (1)"), ("controller.eps", "eps (N)")],
                  out / "scheduling.png", "Scheduling parameter and distance to the domain"),
            _plot(main, [("controller.F_req", "F_req requested (N)"),
                         ("plant.F_sa", "F_sa delivered (N)"),
                         ("plant.zs_ddot", "zs_ddot (m/s²)")],
                  out / "forces.png", "Requested and delivered damper force, alpha = 0.5"),
            _plot(healthy, [("plant.zs", "zs (m)"), ("plant.zdef", "zdef (m)"),
                            ("plant.zs_ddot", "zs_ddot (m/s²)")],
                  out / "healthy.png", "Healthy damper (alpha = 1)"),
        ]
    if scenario in ("rough", "rough_realistic"):
        return [_rough_figure(done, out)]
    raise KeyError(f"no figures defined for scenario {scenario!r}")
