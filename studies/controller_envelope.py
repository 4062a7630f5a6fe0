"""The controller issue's envelope, in process: J of every mode on every row, the checks.

Rows: the 3 cm and 6 cm bumps at 20, 30, 50, 70, 90 km/h (6 s) and ISO 8608 A-D at 30, 60,
90 km/h (20 s, seeds 1, 2); faults alpha 1, 0.7, 0.5, 0.3 and a step 1 -> 0.5 at 10 s (ISO
rows only: a bump row lasts 6 s). Modes: ftc (estimator in the loop), nominal, oracle-ftc
(the true alpha), passive c0 and c_min; configurations paper (true state) and realistic
(sensors, default noise, the controller's own observer).

Estimator: the paper configuration runs the FafeEstimator core on the true zdef, zdef_dot;
the realistic configuration its sensors mode (fmus/core/fafe_sensors.py) on the three
measurements and F_req, stepped before the controller as in the Gauss-Seidel order of the
realistic system (plant, sensors, estimator, controller, road, fault).

    nice -n 10 .venv/bin/python studies/controller_envelope.py [--out results/envelope]
        [--redo realistic/ftc ...]   # recompute only these runs into an existing JSON

writes controller_envelope.json (every run's metrics and J), controller_envelope.md (the
table and the misses) and controller_envelope.png (heatmap of J relative to nominal).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from controller_study import SIGMA, alpha_of, road_of

from fmus.core.controller_ecu import ControllerEcu
from fmus.core.design import Design
from fmus.core.fafe import FafeEstimator
from fmus.core.fafe_sensors import SensorFafeEstimator
from fmus.core.lpv_controller import DEFAULT_MU, LpvController
from fmus.core.model import TABLE1
from fmus.core.quarter_car import QuarterCar
from fmus.core.sensors import Sensors
from fmus.core.suspension_observer import SuspensionObserver
from fmus.metrics import performance_index
from synthesis import artifact as art_io

P = TABLE1
BUMPS = [dict(road="bump", height=hgt, speed=v) for hgt in (0.03, 0.06)
         for v in (20, 30, 50, 70, 90)]
ISO = [dict(road="iso", cls=c, speed=v, seed=s) for c in "ABCD" for v in (30, 60, 90)
       for s in (1, 2)]
FAULTS = (1.0, 0.7, 0.5, 0.3, "step")
LPV_MODES = ("ftc", "nominal", "oracle")
CONFIGS = ("paper", "realistic")


def row_name(row: dict) -> str:
    if row["road"] == "bump":
        return f"bump {row['height'] * 100:.0f} cm {row['speed']} km/h"
    return f"ISO {row['cls']} {row['speed']} km/h s{row['seed']}"


def run(art: Design, row: dict, mode: str, config: str, h: float = 1e-3) -> dict:
    """One run; mode: ftc | nominal | oracle | c0 | c_min."""
    road, T = road_of(row)
    alpha = alpha_of(row)
    plant = QuarterCar(P)
    n = int(round(T / h))
    lpv = mode in LPV_MODES
    law = LpvController(art.controller, P, mu=DEFAULT_MU,
                        rho_min=art.controller.rho_min,
                        rho_max=art.controller.rho_max,
                        fault_tolerant=mode in ("ftc", "oracle")) if lpv else None
    est = None
    if mode == "ftc":
        est = (SensorFafeEstimator(art.observer.sensors, P) if config == "realistic"
               else FafeEstimator(art.observer, P))
    if lpv:
        ecu = ControllerEcu(law, P, "sensors" if config == "realistic" else "state",
                            SuspensionObserver(P) if config == "realistic" else None)
    if lpv and config == "realistic":
        sens = Sensors(SIGMA, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 11 + row.get("seed", 0))
    c_pass = P.c0 if mode == "c0" else P.c_min
    acc = np.empty(n + 1)
    zdef = np.empty(n + 1)
    ft = np.empty(n + 1)
    zs = np.empty(n + 1)
    ah_trace = np.ones(n + 1)
    F, ah = 0.0, 1.0
    if est is not None and config == "realistic":
        ah = est.outputs(F)[1]
    for k in range(n + 1):
        t = k * h
        zr, zrd = road(t)
        a = alpha(t)
        x = plant.x
        acc[k] = plant.accelerations(zr, F, a)[0]
        zdef[k], ft[k], zs[k] = x[0] - x[2], P.kt * (x[2] - zr), x[0]
        ah_trace[k] = ah
        if k == n:
            break
        plant.step(h, zr, zrd, F, a)
        x = plant.x
        if not lpv:
            F = (c_pass * (x[1] - x[3])) if mode == "c0" else 0.0
            continue
        if config == "realistic":
            # the sensors read the plant at t + h, its road extrapolated over the step
            ac = plant.accelerations(zr + zrd * h, F, a)
            sens.step(h)
            y = sens.measure((x[0] - x[2], ac[0], ac[1]))
            if est is not None:
                est.step(h, y[0], y[1], y[2], F)
                ah = est.outputs(F)[1]
            if mode == "oracle":
                ah = alpha(t + h)
            ecu.sample_sensors(h, *y, ah)
        else:
            if est is not None:
                est.step(h, x[0] - x[2], x[1] - x[3], F)
                ah = est.outputs(x[0] - x[2], x[1] - x[3], F)[1]
            if mode == "oracle":
                ah = alpha(t + h)
            ecu.sample_state(h, x[0], x[1], x[2], x[3], zr, ah)  # road of t: steps last
        F = law.F_req
    return {"rms_zs_ddot": float(np.sqrt(np.mean(acc ** 2))),
            "peak_zdef": float(np.max(np.abs(zdef))),
            "rms_F_tire": float(np.sqrt(np.mean(ft ** 2))),
            "peak_zs": float(np.max(np.abs(zs))),
            "alpha_hat_mean_last5s": float(np.mean(ah_trace[-int(5.0 / h):]))}


def faults_for(row: dict):
    return FAULTS if row["road"] == "iso" else FAULTS[:-1]


def envelope(art: dict, rows, log=print) -> list[dict]:
    out = []
    t0 = time.perf_counter()
    for row in rows:
        ref = run(art, dict(row, alpha=1.0), "c0", "paper")
        for f in faults_for(row):
            r = dict(row, alpha=f)
            rec = {"row": row_name(row), "road": row, "alpha": f, "runs": {}}
            for mode in ("c0", "c_min"):
                m = ref if (mode == "c0" and f == 1.0) else run(art, r, mode, "paper")
                rec["runs"][mode] = {**m, "J": performance_index(m, ref)["J"]}
            for config in CONFIGS:
                for mode in LPV_MODES:
                    m = run(art, r, mode, config)
                    rec["runs"][f"{config}/{mode}"] = {**m, **{
                        f"J_{k}" if k != "J" else k: v
                        for k, v in performance_index(m, ref).items()}}
            out.append(rec)
            log(f"{rec['row']:26s} alpha {f!s:5s} "
                + " ".join(f"{k} {v['J']:.3f}" for k, v in rec["runs"].items())
                + f"  [{time.perf_counter() - t0:.0f} s]")
    return out


def checks(recs: list[dict], mode: str, config: str) -> list[tuple[str, str, str]]:
    """The issue's acceptance figures for ``mode`` (ftc or oracle) in ``config``."""
    healthy = {r["row"]: r for r in recs if r["alpha"] == 1.0}
    misses = []
    for r in recs:
        ftc, nom = r["runs"][f"{config}/{mode}"], r["runs"][f"{config}/nominal"]
        jh = healthy[r["row"]]["runs"][f"{config}/nominal"]["J"]
        tag = f"{r['row']}, alpha {r['alpha']}"
        if r["alpha"] == 1.0:
            if abs(ftc["J"] / nom["J"] - 1.0) > 0.01:
                misses.append((tag, "healthy not within 1 %",
                               f"J {ftc['J']:.4f} vs nominal {nom['J']:.4f}"))
            continue
        if ftc["J"] > 1.005 * nom["J"]:
            misses.append((tag, "harm", f"J {ftc['J']:.4f} vs nominal {nom['J']:.4f} "
                           f"({100 * (ftc['J'] / nom['J'] - 1):+.1f} %)"))
        if nom["J"] > 1.02 * jh and ftc["J"] > 0.5 * (nom["J"] + jh):
            closed = (nom["J"] - ftc["J"]) / (nom["J"] - jh)
            misses.append((tag, "recovery < 1/2", f"nominal {nom['J']:.4f}, healthy {jh:.4f}, "
                           f"{mode} {ftc['J']:.4f}: closes {100 * closed:.0f} % of the gap"))
        if ftc["peak_zdef"] > nom["peak_zdef"]:
            misses.append((tag, "peak zdef above nominal",
                           f"{1e3 * ftc['peak_zdef']:.3f} vs {1e3 * nom['peak_zdef']:.3f} mm"))
        road = r["road"]
        if (road["road"] == "bump" and road["height"] == 0.03 and road["speed"] == 30
                and r["alpha"] == 0.5):
            for key in ("peak_zs", "peak_zdef"):
                if not ftc[key] < nom[key]:
                    misses.append((tag, f"paper claim {key}",
                                   f"{1e3 * ftc[key]:.3f} vs {1e3 * nom[key]:.3f} mm"))
    return misses


def base_checks(recs: list[dict], config: str) -> list[tuple[str, str, str]]:
    misses = []
    for r in recs:
        if r["alpha"] != 1.0:
            continue
        nom, c0 = r["runs"][f"{config}/nominal"], r["runs"]["c0"]
        road = r["road"]
        acc = nom["rms_zs_ddot"] / c0["rms_zs_ddot"]
        if (road["road"] == "iso" or road["speed"] == 30) and acc > 0.9:
            misses.append((r["row"], "base: RMS zs_ddot not 10 % below c0", f"{acc:.3f}"))
        if road["road"] == "bump" and nom["J"] > 1.0:
            misses.append((r["row"], "base: J above c0", f"{nom['J']:.4f}"))
    return misses


def markdown(recs: list[dict]) -> str:
    lines = ["# Controller envelope (in-process cores; `studies/controller_envelope.py`)", "",
             "J: mean of RMS zs_ddot, peak |zdef|, RMS F_tire, each over the healthy passive "
             "c0 car on the same road (lower is better). p = paper configuration (true "
             "state), r = realistic (sensors, the controller's own observer, the sensor "
             "estimator). ftc: estimator in the loop; oracle: the true alpha.", "",
             "| row | alpha | c0 | c_min | p nominal | p ftc | p oracle | r nominal | r ftc | "
             "r oracle |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in recs:
        R = r["runs"]
        lines.append(f"| {r['row']} | {r['alpha']} | {R['c0']['J']:.3f} | "
                     f"{R['c_min']['J']:.3f} | "
                     + " | ".join(f"{R[f'{c}/{m}']['J']:.3f}" for c in CONFIGS
                                  for m in ("nominal", "ftc", "oracle")) + " |")
    for config in CONFIGS:
        lines += ["", f"## Misses, {config} configuration", ""]
        for m in base_checks(recs, config):
            lines.append(f"- {m[0]}: {m[1]} ({m[2]})")
        for mode in ("oracle", "ftc"):
            ms = checks(recs, mode, config)
            lines.append(f"- **{mode}**: {len(ms)} misses")
            lines += [f"  - {a}: {b} ({c})" for a, b, c in ms]
    return "\n".join(lines) + "\n"


def heatmap(recs: list[dict], path: Path) -> None:
    """J of FTC (estimator in the loop) and of the oracle relative to LPV nominal, per
    road and speed (rows; ISO rows averaged over the seeds) and fault (columns), one panel
    per configuration and mode, each cell annotated."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def road_key(r):
        road = r["road"]
        if road["road"] == "bump":
            return f"bump {road['height'] * 100:.0f} cm {road['speed']} km/h"
        return f"ISO {road['cls']} {road['speed']} km/h"

    rows = list(dict.fromkeys(road_key(r) for r in recs))
    faults = list(dict.fromkeys(str(r["alpha"]) for r in recs))
    panels = [(c, m) for c in CONFIGS for m in ("ftc", "oracle")]
    M = np.full((len(panels), len(rows), len(faults)), np.nan)
    for k, (c, m) in enumerate(panels):
        for i, rk in enumerate(rows):
            for j, f in enumerate(faults):
                v = [100 * (r["runs"][f"{c}/{m}"]["J"] / r["runs"][f"{c}/nominal"]["J"] - 1)
                     for r in recs if road_key(r) == rk and str(r["alpha"]) == f]
                if v:
                    M[k, i, j] = np.mean(v)
    lim = max(5.0, float(np.nanmax(np.abs(M))))
    fig, axes = plt.subplots(1, len(panels), figsize=(3.0 * len(panels) + 1.2,
                                                     0.28 * len(rows) + 1.8), sharey=True)
    for ax, (c, m), A in zip(axes, panels, M):
        im = ax.imshow(A, aspect="auto", cmap="RdBu_r", vmin=-lim, vmax=lim)
        for (i, j), v in np.ndenumerate(A):
            if np.isfinite(v):
                ax.text(j, i, f"{v:+.1f}", ha="center", va="center", fontsize=6,
                        color="white" if abs(v) > 0.6 * lim else "black")
        ax.set_xticks(range(len(faults)), [f if f != "step" else "1→0.5" for f in faults],
                      fontsize=7)
        ax.set_xlabel("alpha", fontsize=8)
        who = "FTC (alpha_hat)" if m == "ftc" else "oracle (true alpha)"
        ax.set_title(f"{c} configuration\n{who}", fontsize=8)
    axes[0].set_yticks(range(len(rows)), rows, fontsize=7)
    fig.colorbar(im, ax=axes, label="J relative to LPV nominal (%), blue: better",
                 shrink=0.8)
    fig.suptitle("The FTC law on the envelope: J against LPV nominal without FTC "
                 "(ISO rows: mean of 2 seeds)", fontsize=9)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/envelope"))
    ap.add_argument("--quick", action="store_true", help="3 cm bumps and ISO C seed 1 only")
    ap.add_argument("--replot", action="store_true",
                    help="only rewrite the table and the figure from the existing JSON")
    ap.add_argument("--redo", nargs="+", default=(), metavar="CONFIG/MODE",
                    help="recompute only these runs into the existing JSON (e.g. "
                         "realistic/ftc)")
    ns = ap.parse_args(argv)
    art = art_io.load()
    rows = BUMPS + ISO
    if ns.quick:
        rows = [r for r in rows if r.get("height", 0.03) == 0.03
                and r.get("cls", "C") == "C" and r.get("seed", 1) == 1]
    if ns.replot:
        recs = json.loads((ns.out / "controller_envelope.json").read_text())
    elif ns.redo:
        recs = json.loads((ns.out / "controller_envelope.json").read_text())
        t0 = time.perf_counter()
        for rec in recs:
            ref = rec["runs"]["c0"] if rec["alpha"] == 1.0 else None
            if ref is None:
                ref = next(r["runs"]["c0"] for r in recs
                           if r["row"] == rec["row"] and r["alpha"] == 1.0)
            for key in ns.redo:
                config, mode = key.split("/")
                m = run(art, dict(rec["road"], alpha=rec["alpha"]), mode, config)
                rec["runs"][key] = {**m, **{f"J_{k}" if k != "J" else k: v for k, v in
                                            performance_index(m, ref).items()}}
            print(f"{rec['row']:26s} alpha {rec['alpha']!s:5s} " + " ".join(
                f"{k} {rec['runs'][k]['J']:.3f}" for k in ns.redo)
                + f"  [{time.perf_counter() - t0:.0f} s]", flush=True)
    else:
        recs = envelope(art, rows, log=lambda s: print(s, flush=True))
    ns.out.mkdir(parents=True, exist_ok=True)
    (ns.out / "controller_envelope.json").write_text(json.dumps(recs, indent=1))
    (ns.out / "controller_envelope.md").write_text(markdown(recs))
    heatmap(recs, ns.out / "controller_envelope.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
