"""Co-simulation against the monolithic reference, and its convergence in the step.

The reference is the same closed loop simulated in one process without FMUs
(``synthesis.closed_loop``: the same numerical cores, at a much finer step). The
co-simulation runs the bump system through the FMUs and the fmpy master at communication
steps 4, 2, 1 and 0.5 ms; the error is the largest deviation of zs, zdef and alpha_hat
from the reference on the co-simulation's grid, and the observed order
p = log2(e(2h) / e(h)).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..engine.cosim import simulate
from ..engine.results import atomic_write
from ..scenarios import STOP_TIME, bump_system

STEPS = (4e-3, 2e-3, 1e-3, 5e-4)
REF_STEP = 1e-4
SIGNALS = (("zs", "plant.zs"), ("zdef", "plant.zdef"), ("alpha_hat", "estimator.alpha_hat"))


def reference(alpha: float, mode: str, h: float = REF_STEP) -> dict[str, np.ndarray]:
    from fmus.build import ARTIFACT
    from synthesis.artifact import load
    from synthesis.closed_loop import simulate as monolithic

    return monolithic(load(ARTIFACT), alpha=alpha, mode=mode, h=h,
                      t_end=STOP_TIME)


def _peaks(zs, zdef, alpha_hat) -> dict[str, float]:
    return {"peak_zs": float(np.max(np.abs(zs))), "peak_zdef": float(np.max(np.abs(zdef))),
            "alpha_hat_final": float(alpha_hat[-1])}


def study(fmu_dir: Path, alpha: float = 0.5, mode: str = "ftc", steps=STEPS,
          ref_step: float = REF_STEP, sink=None, wrap=None) -> dict:
    """Errors of the co-simulation at each step against the fine-step monolithic run.
    ``wrap(items, label, total)`` may wrap the runs (the reference first) in a progress
    bar."""
    jobs = [None, *steps]  # None: the reference
    if wrap is not None:
        jobs = wrap(jobs, f"convergence {mode}", len(jobs))
    rows = []
    for h in jobs:
        if h is None:
            ref = reference(alpha, mode, ref_step)
            ref_peaks = _peaks(ref["zs"], ref["zdef"], ref["alpha_hat"])
            continue
        stride = round(h / ref_step)
        if abs(stride * ref_step - h) > 1e-12:
            raise ValueError(f"step {h} is not a multiple of the reference step {ref_step}")
        res = simulate(bump_system(fmu_dir, alpha, mode == "ftc", f"{mode}_h{h:g}"),
                       STOP_TIME, h, sink=sink)
        row = {"step": h, "wall_time": res.metadata["wall_time"]}
        for key, col in SIGNALS:
            row[f"max_err_{key}"] = float(np.max(np.abs(res[col] - ref[key][::stride])))
        peaks = _peaks(res["plant.zs"], res["plant.zdef"], res["estimator.alpha_hat"])
        for k, v in peaks.items():
            row[k] = v
            row[f"rel_err_{k}"] = abs(v - ref_peaks[k]) / abs(ref_peaks[k])
        rows.append(row)
    for prev, row in zip(rows, rows[1:]):
        for key, _ in SIGNALS:
            e0, e1 = prev[f"max_err_{key}"], row[f"max_err_{key}"]
            ratio = prev["step"] / row["step"]
            row[f"order_{key}"] = (math.log(e0 / e1) / math.log(ratio)
                                   if e0 > 0 and e1 > 0 else None)
    return {"alpha": alpha, "mode": mode, "reference_step": ref_step,
            "reference": ref_peaks, "rows": rows}


def write(report: dict, out: Path) -> list[Path]:
    """convergence.json, convergence.md and a log-log plot of the errors."""
    from .plots import plt, save

    out = Path(out)
    tag = f"{report['mode']}_alpha{report['alpha']:g}"
    paths = [out / f"convergence_{tag}.json", out / f"convergence_{tag}.md",
             out / f"convergence_{tag}.png"]
    atomic_write(paths[0], json.dumps(report, indent=2, sort_keys=True) + "\n")
    lines = [f"Co-simulation ({report['mode']}, alpha = {report['alpha']:g}) against the "
             f"monolithic reference at {report['reference_step'] * 1e3:g} ms",
             "",
             "| step (ms) | max err zs (m) | order | max err zdef (m) | order | "
             "max err alpha_hat | order | rel err peak zs | rel err peak zdef | "
             "rel err alpha_hat(6 s) |",
             "|---" * 10 + "|"]

    def fmt(x, f="{:.3g}"):
        return "-" if x is None else f.format(x)

    for r in report["rows"]:
        lines.append(
            f"| {r['step'] * 1e3:g} | {fmt(r['max_err_zs'])} | {fmt(r.get('order_zs'), '{:.2f}')} "
            f"| {fmt(r['max_err_zdef'])} | {fmt(r.get('order_zdef'), '{:.2f}')} "
            f"| {fmt(r['max_err_alpha_hat'])} | {fmt(r.get('order_alpha_hat'), '{:.2f}')} "
            f"| {r['rel_err_peak_zs']:.2%} | {r['rel_err_peak_zdef']:.2%} "
            f"| {r['rel_err_alpha_hat_final']:.2%} |")
    atomic_write(paths[1], "\n".join(lines) + "\n")
    fig, (ax_m, ax_a) = plt.subplots(1, 2, figsize=(9.5, 4))
    h = np.array([r["step"] for r in report["rows"]])
    ms = h * 1e3
    for ax, keys, ylabel in ((ax_m, ("zs", "zdef"), "largest error (m)"),
                             (ax_a, ("alpha_hat",), "largest error of alpha_hat (1)")):
        for key in keys:
            err = [r[f"max_err_{key}"] for r in report["rows"]]
            ax.loglog(ms, err, "o-", label=f"max |{key} - reference|")
        first = report["rows"][0][f"max_err_{keys[0]}"]
        ax.loglog(ms, first * h / h[0], "k:", label="slope 1 (first order)")
        ax.set_xticks(ms, [f"{x:g}" for x in ms])
        ax.minorticks_off()
        ax.set_xlabel("communication step (ms)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle(f"Co-simulation vs the monolithic loop at {report['reference_step'] * 1e3:g} "
                 f"ms: {report['mode']}, alpha = {report['alpha']:g}")
    fig.tight_layout()
    save(fig, paths[2])
    return paths
