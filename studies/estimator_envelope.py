"""The fault estimator on the operating envelope, in-process.

Runs the monolithic reference loop (synthesis/closed_loop.py, bit-identical to the FMU
co-simulation at the same step, tests/synthesis/test_reference.py) over the grid of the issue, FTC
in the loop, and writes results/envelope/estimator.{json,md} and estimator_alpha_hat.png:

* realistic configuration (Sensors, estimator in sensors mode, controller on estimates),
  default sensor noise, 1 ms, 20 s, seeds 1 and 2 (road and sensors):
  - constant faults alpha 0.3, 0.5, 0.7 on ISO 8608 A, B, C, D at 30, 60, 90 km/h: mean
    |alpha_hat - alpha| over 10-20 s (<= 0.03 on B-D, <= 0.10 on A);
  - healthy car on every road: mean alpha_hat and its 5th percentile over 5-20 s (>= 0.96,
    >= 0.90);
  - step 1 -> 0.5 at 10 s on B, C, D: the time from which alpha_hat stays within 0.05 of
    0.5 (<= 11.0 s);
  - the paper's bump (3 cm, 4.17 m, alpha 0.5, 30 km/h): settle time (<= 1.6 s; paper
    configuration <= 2.5 s); 3 cm and 6 cm bumps at 20-90 km/h, a 1 cm bump at 10 km/h;
* the same figures with the plant's sprung mass at 0.8 and 1.2 times nominal (the
  estimator keeps its nominal parameters and learns ms), with twice the default sensor noise
  (the estimator not told), and at 0.5 and 2 ms on representative rows (``--steps``: those
  rows alone at 0.1, 0.25, 0.5, 1 and 2 ms).

    nice -n 10 .venv/bin/python studies/estimator_envelope.py [--jobs 2] [--quick | --steps]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from fmus.core.model import TABLE1
from fmus.core.road import PAPER_BUMP_LENGTH
from fmus.core.sensors import DEFAULT_SIGMA
from fmus.metrics import settle_time
from synthesis.artifact import load
from synthesis.closed_loop import simulate

ROOT = Path(__file__).resolve().parents[1]

CLASSES = "ABCD"
SPEEDS = (30, 60, 90)
FAULTS = (0.3, 0.5, 0.7)
SEEDS = (1, 2)
T_END = 20.0
BUMP_SPEEDS = (20, 30, 50, 70, 90)
LIMITS = {"constant": 0.03, "constant_A": 0.10, "healthy_mean": 0.96, "healthy_p5": 0.90,
          "step_settle": 11.0, "bump_settle": 1.6, "paper_bump_settle": 2.5}
MASS_SLACK = 0.05  # "the same figures within 0.05" for the +-20 % sprung mass


def iso(cls: str, speed: float, seed: int) -> dict:
    return {"profile": 2, "road_class": CLASSES.index(cls) + 1, "seed": seed, "speed": speed}


def bump(height: float, speed: float, length: float = PAPER_BUMP_LENGTH) -> dict:
    return {"profile": 1, "bump_height": height, "bump_start": 1.0, "bump_length": length,
            "speed": speed}


def rows(quick: bool = False) -> list[dict]:
    """Every run of the study: group, variant (nominal, mass, noise, step), parameters."""
    seeds = SEEDS[:1] if quick else SEEDS
    classes = "BD" if quick else CLASSES
    speeds = (30, 90) if quick else SPEEDS
    out: list[dict] = []

    def add(group: str, variant: str, **kw) -> None:
        out.append({"group": group, "variant": variant, "config": "realistic", "h": 1e-3,
                    "mass": 1.0, "noise": 1.0, "t_end": T_END, **kw})

    variants = [("nominal", {}), ("mass 0.8", {"mass": 0.8}), ("mass 1.2", {"mass": 1.2}),
                ("noise x2", {"noise": 2.0})]
    for variant, kw in variants:
        for cls in classes:
            for v in speeds:
                for seed in seeds:
                    for a in FAULTS:
                        add("constant", variant, road=iso(cls, v, seed),
                            fault={"alpha0": a}, alpha=a, seed=seed, **kw)
                    add("healthy", variant, road=iso(cls, v, seed), fault={"alpha0": 1.0},
                        alpha=1.0, seed=seed, **kw)
                    if cls != "A":
                        add("step", variant, road=iso(cls, v, seed),
                            fault={"shape": 2, "alpha0": 1.0, "alpha1": 0.5, "t0": 10.0},
                            alpha=0.5, seed=seed, **kw)
        for seed in seeds:
            add("paper bump", variant, road=bump(0.03, 30), fault={"alpha0": 0.5}, alpha=0.5,
                seed=seed, t_end=6.0, **kw)
    out.append({"group": "paper bump", "variant": "paper configuration", "config": "paper",
                "h": 1e-3, "mass": 1.0, "noise": 0.0, "t_end": 6.0, "road": bump(0.03, 30),
                "fault": {"alpha0": 0.5}, "alpha": 0.5, "seed": 0})
    for height in (0.03, 0.06):
        for v in ((30,) if quick else BUMP_SPEEDS):
            for a in (0.5, 1.0):
                for seed in seeds:
                    add("bumps", "nominal", road=bump(height, v), fault={"alpha0": a},
                        alpha=a, seed=seed, t_end=6.0)
    for a in (0.3, 0.5, 1.0):
        for seed in (1, 2, 3):
            add("slow bump", "nominal", road=bump(0.01, 10), fault={"alpha0": a}, alpha=a,
                seed=seed, t_end=8.0)
    for h in (5e-4, 2e-3):
        for seed in seeds:
            variant = f"h = {h * 1e3:g} ms"
            for a in (0.3, 1.0):
                add("constant" if a < 1 else "healthy", variant, road=iso("C", 60, seed),
                    fault={"alpha0": a}, alpha=a, seed=seed, h=h)
            add("step", variant, road=iso("C", 60, seed),
                fault={"shape": 2, "alpha0": 1.0, "alpha1": 0.5, "t0": 10.0}, alpha=0.5,
                seed=seed, h=h)
            add("paper bump", variant, road=bump(0.03, 30), fault={"alpha0": 0.5}, alpha=0.5,
                seed=seed, t_end=6.0, h=h)
    return out


STEPS = (1e-4, 2.5e-4, 5e-4, 1e-3, 2e-3)


def step_rows() -> list[dict]:
    """``--steps``: representative rows (ISO C at 60 km/h, seed 1; the paper's bump) at
    every communication step of the validated range."""
    out = []
    for h in STEPS:
        base = {"variant": f"h = {h * 1e3:g} ms", "config": "realistic", "h": h, "mass": 1.0,
                "noise": 1.0, "t_end": T_END, "seed": 1, "road": iso("C", 60, 1)}
        out += [{**base, "group": "constant", "fault": {"alpha0": 0.3}, "alpha": 0.3},
                {**base, "group": "healthy", "fault": {"alpha0": 1.0}, "alpha": 1.0},
                {**base, "group": "step", "alpha": 0.5,
                 "fault": {"shape": 2, "alpha0": 1.0, "alpha1": 0.5, "t0": 10.0}},
                {**base, "group": "paper bump", "road": bump(0.03, 30), "t_end": 6.0,
                 "fault": {"alpha0": 0.5}, "alpha": 0.5}]
    return out


def _sensors(row: dict) -> dict:
    s = {"seed": int(row["seed"])}
    for c, sigma in DEFAULT_SIGMA.items():
        s[f"sigma_{c}"] = sigma * row["noise"]
    return s


def run(row: dict) -> dict:
    """One run: the figures of its group and a decimated alpha_hat(t)."""
    art = load()
    plant_p = replace(TABLE1, ms=TABLE1.ms * row["mass"])
    kw = dict(mode="ftc", h=row["h"], t_end=row["t_end"], config=row["config"],
              road=row["road"], fault=row["fault"], plant_p=plant_p)
    if row["config"] == "realistic":
        kw["sensors"] = _sensors(row)
    t0 = time.perf_counter()
    r = simulate(art, **kw)
    wall = time.perf_counter() - t0
    t, ah, a = r["t"], r["alpha_hat"], row["alpha"]
    res: dict = {"wall_s": wall, "alpha_hat_final": float(ah[-1]),
                 "alpha_hat_min": float(np.min(ah))}
    g = row["group"]
    if g == "constant":
        m = t >= 10.0
        res["err"] = float(np.mean(np.abs(ah[m] - a)))
    elif g == "healthy":
        m = t >= 5.0
        res["mean"] = float(np.mean(ah[m]))
        res["p5"] = float(np.percentile(ah[m], 5))
    elif g == "step":
        m = t >= 10.0
        res["settle"] = settle_time(t[m], ah[m], a)
    else:
        res["settle"] = settle_time(t, ah, a)
    if "ms_hat" in r:
        res["ms_hat_final"] = float(r["ms_hat"][-1])
    every = max(1, int(round(0.01 / row["h"])))
    res["t"] = t[::every].tolist()
    res["alpha_hat"] = ah[::every].tolist()
    res["alpha"] = r["alpha"][::every].tolist()
    return res


def passes(row: dict, res: dict) -> bool | None:
    """The acceptance figure of the row (None where the issue asks only for a report)."""
    g, variant = row["group"], row["variant"]
    slack = MASS_SLACK if variant.startswith("mass") else 0.0
    if variant.startswith("noise"):
        return None
    if g == "constant":
        if row["road"]["road_class"] == 1:
            return res["err"] <= LIMITS["constant_A"]
        return res["err"] <= LIMITS["constant"] + slack
    if g == "healthy":
        return res["mean"] >= LIMITS["healthy_mean"] - slack and \
            res["p5"] >= LIMITS["healthy_p5"] - slack
    s = res.get("settle")
    if g == "step":
        return s is not None and s <= LIMITS["step_settle"]
    if g == "paper bump":
        lim = LIMITS["paper_bump_settle"] if row["config"] == "paper" else LIMITS["bump_settle"]
        return s is not None and s <= lim
    return None


def label(row: dict) -> str:
    rd = row["road"]
    if rd["profile"] == 2:
        road = f"ISO {CLASSES[rd['road_class'] - 1]} {rd['speed']:g} km/h"
    else:
        road = f"bump {rd['bump_height'] * 100:g} cm {rd['speed']:g} km/h"
    return f"{road}, seed {row['seed']}"


def _fmt(v) -> str:
    if v is None:
        return "never"
    return f"{v:.4f}" if isinstance(v, float) else str(v)


def table(rows_: list[dict], results: list[dict]) -> str:
    """Markdown: one line per run, grouped."""
    lines = []
    order = ("constant", "healthy", "step", "paper bump", "bumps", "slow bump")
    for g in order:
        sel = [(r, s) for r, s in zip(rows_, results) if r["group"] == g]
        if not sel:
            continue
        lines += [f"### {g}", ""]
        if g == "constant":
            lines += ["| variant | road | alpha | mean abs err 10-20 s | ms_hat (kg) | pass |",
                      "|---|---|---|---|---|---|"]
            for r, s in sel:
                lines.append(f"| {r['variant']} | {label(r)} | {r['alpha']} | "
                             f"{s['err']:.4f} | {s.get('ms_hat_final', math.nan):.1f} | "
                             f"{_pass(passes(r, s))} |")
        elif g == "healthy":
            lines += ["| variant | road | mean alpha_hat 5-20 s | 5th pct | min | pass |",
                      "|---|---|---|---|---|---|"]
            for r, s in sel:
                lines.append(f"| {r['variant']} | {label(r)} | {s['mean']:.4f} | "
                             f"{s['p5']:.4f} | {s['alpha_hat_min']:.4f} | "
                             f"{_pass(passes(r, s))} |")
        else:
            lines += ["| variant | road | alpha | settle (s) | final | min | pass |",
                      "|---|---|---|---|---|---|---|"]
            for r, s in sel:
                lines.append(f"| {r['variant']} | {label(r)} | {r['alpha']} | "
                             f"{_fmt(s.get('settle'))} | {s['alpha_hat_final']:.4f} | "
                             f"{s['alpha_hat_min']:.4f} | {_pass(passes(r, s))} |")
        lines.append("")
    return "\n".join(lines)


def _pass(p: bool | None) -> str:
    return "report" if p is None else ("yes" if p else "**NO**")


def summary(rows_: list[dict], results: list[dict]) -> str:
    """One line per group and variant: how many rows pass, the worst figure."""
    out = ["| group | variant | rows | pass | worst |", "|---|---|---|---|---|"]
    keys: dict[tuple[str, str], list] = {}
    for r, s in zip(rows_, results):
        keys.setdefault((r["group"], r["variant"]), []).append((r, s))
    for (g, v), sel in keys.items():
        verdicts = [passes(r, s) for r, s in sel]
        n_pass = sum(1 for p in verdicts if p)
        judged = sum(1 for p in verdicts if p is not None)
        if g == "constant":
            worst = max(s["err"] for _, s in sel if _["road"]["road_class"] > 1) \
                if any(r["road"]["road_class"] > 1 for r, _ in sel) else math.nan
            worst_a = [s["err"] for r, s in sel if r["road"]["road_class"] == 1]
            w = f"err {worst:.4f} (B-D)" + (f", {max(worst_a):.4f} (A)" if worst_a else "")
        elif g == "healthy":
            w = (f"mean {min(s['mean'] for _, s in sel):.4f}, "
                 f"p5 {min(s['p5'] for _, s in sel):.4f}")
        else:
            st = [s.get("settle") for _, s in sel]
            w = "settle " + ("never" if any(x is None for x in st)
                             else f"{max(st):.3f} s")
            w += f", final {min(s['alpha_hat_final'] for _, s in sel):.3f}-" \
                 f"{max(s['alpha_hat_final'] for _, s in sel):.3f}"
        out.append(f"| {g} | {v} | {len(sel)} | "
                   f"{f'{n_pass}/{judged}' if judged else 'report'} | {w} |")
    return "\n".join(out)


def compact(rows_: list[dict], results: list[dict]) -> str:
    """The tables of docs/results.md: per road, the worst over faults and seeds; per
    variant; bumps."""
    by = {}
    for r, s in zip(rows_, results):
        by.setdefault((r["group"], r["variant"]), []).append((r, s))

    def road_key(r):
        rd = r["road"]
        return (rd["road_class"], rd["speed"]) if rd["profile"] == 2 else None

    out = []
    for variant in ("nominal", "mass 0.8", "mass 1.2", "noise x2"):
        cons = by.get(("constant", variant), [])
        heal = by.get(("healthy", variant), [])
        step = by.get(("step", variant), [])
        if not cons:
            continue
        out += [f"**{variant}** (worst of seeds {', '.join(str(x) for x in SEEDS)})", "",
                "| road | err alpha 0.3 | err 0.5 | err 0.7 | healthy mean | healthy p5 | "
                "healthy min (0-20 s) | step: settled from (s) |",
                "|---|---|---|---|---|---|---|---|"]
        keys = sorted({road_key(r) for r, _ in cons})
        for k in keys:
            errs = [max(s["err"] for r, s in cons if road_key(r) == k and r["alpha"] == a)
                    for a in FAULTS]
            hs = [s for r, s in heal if road_key(r) == k]
            st = [s["settle"] for r, s in step if road_key(r) == k]
            st_txt = "" if not st else ("never" if None in st else f"{max(st):.3f}")
            out.append(f"| ISO {CLASSES[k[0] - 1]} {k[1]:g} km/h | " +
                       " | ".join(f"{e:.4f}" for e in errs) +
                       f" | {min(s['mean'] for s in hs):.4f} | {min(s['p5'] for s in hs):.4f}"
                       f" | {min(s['alpha_hat_min'] for s in hs):.3f} | {st_txt} |")
        out.append("")
    out += ["| bump | alpha | settle (s), seed 1 / 2 | final | min after the bump start |",
            "|---|---|---|---|---|"]
    for key in (("paper bump", "paper configuration"), ("paper bump", "nominal"),
                ("bumps", "nominal"), ("slow bump", "nominal")):
        groups: dict = {}
        for r, s in by.get(key, []):
            groups.setdefault((r["road"]["bump_height"], r["road"]["speed"], r["alpha"]),
                              []).append(s)
        for (hgt, v, a), ss in sorted(groups.items()):
            name = f"{hgt * 100:g} cm, {v:g} km/h" + (" (paper config.)" if
                                                       key[1].startswith("paper") else "")
            out.append(f"| {name} | {a} | " + " / ".join(_fmt(s["settle"]) for s in ss) +
                       " | " + " / ".join(f"{s['alpha_hat_final']:.3f}" for s in ss) +
                       " | " + " / ".join(f"{s['alpha_hat_min']:.3f}" for s in ss) + " |")
    out.append("")
    out += ["| step h | constant 0.3 err (ISO C 60) | healthy mean / p5 | step settled from | "
            "paper bump settle |", "|---|---|---|---|---|"]
    for variant in ("h = 0.5 ms", "nominal", "h = 2 ms"):
        def pick(g, v=variant, alpha=None, cls=3, speed=60):
            return [s for r, s in by.get((g, v), []) if (r["road"].get("road_class") == cls
                    and r["road"].get("speed") == speed or g == "paper bump")
                    and (alpha is None or r["alpha"] == alpha)]
        c = pick("constant", alpha=0.3)
        hh = pick("healthy")
        st = pick("step")
        pb = pick("paper bump")
        out.append(f"| {variant.replace('nominal', 'h = 1 ms')} | "
                   + " / ".join(f"{s['err']:.4f}" for s in c)
                   + " | " + " / ".join(f"{s['mean']:.4f} / {s['p5']:.4f}" for s in hh)
                   + " | " + " / ".join(_fmt(s["settle"]) for s in st)
                   + " | " + " / ".join(_fmt(s["settle"]) for s in pb) + " |")
    return "\n".join(out) + "\n"


def figure(rows_: list[dict], results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(15, 8), sharey=True)
    panels = [("constant", "constant faults, ISO A-D, 30-90 km/h"),
              ("healthy", "healthy car, ISO A-D"),
              ("step", "step 1 -> 0.5 at 10 s, ISO B-D"),
              ("paper bump", "the paper's bump (3 cm, 30 km/h), alpha 0.5"),
              ("bumps", "3 and 6 cm bumps, 20-90 km/h"),
              ("slow bump", "1 cm bump at 10 km/h")]
    colors = {0.3: "tab:red", 0.5: "tab:blue", 0.7: "tab:green", 1.0: "tab:gray"}
    for ax, (g, title) in zip(axes.flat, panels):
        for r, s in zip(rows_, results):
            if r["group"] != g or r["variant"] not in ("nominal", "paper configuration"):
                continue
            c = "k" if r["config"] == "paper" else colors.get(r["alpha"], "tab:purple")
            ax.plot(s["t"], s["alpha_hat"], color=c, lw=0.6, alpha=0.6)
            ax.plot(s["t"], s["alpha"], color=c, lw=1.2, ls="--")
        ax.set_title(title, fontsize=9)
        ax.set_ylim(-0.05, 1.08)
        ax.grid(alpha=0.3)
        ax.set_xlabel("t (s)")
    axes[0, 0].set_ylabel("alpha_hat (solid), alpha (dashed)")
    axes[1, 0].set_ylabel("alpha_hat (solid), alpha (dashed)")
    fig.suptitle("Fault estimator (sensors mode), realistic configuration, default noise, "
                 "LPV-FTC in the loop (black: paper configuration)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "envelope")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="a subset (seed 1, B and D, 30 "
                    "and 90 km/h)")
    ap.add_argument("--steps", action="store_true", help="only representative rows at 0.1, "
                    "0.25, 0.5, 1 and 2 ms (estimator_steps.{json,md})")
    ns = ap.parse_args(argv)
    rs = step_rows() if ns.steps else rows(ns.quick)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, ns.jobs)) as ex:
        results = list(ex.map(run, rs, chunksize=4))
    wall = time.perf_counter() - t0
    ns.out.mkdir(parents=True, exist_ok=True)
    slim = [{k: v for k, v in s.items() if k not in ("t", "alpha_hat", "alpha")}
            for s in results]
    if ns.steps:
        (ns.out / "estimator_steps.json").write_text(json.dumps(
            {"rows": [{**r, **s, "pass": passes(r, s)} for r, s in zip(rs, slim)]},
            indent=1, default=float) + "\n")
        text = summary(rs, slim)
        (ns.out / "estimator_steps.md").write_text(
            "`nice -n 10 .venv/bin/python studies/estimator_envelope.py --steps`\n\n"
            + text + "\n")
        print(text)
        return 0
    (ns.out / "estimator.json").write_text(json.dumps(
        {"limits": LIMITS, "mass_slack": MASS_SLACK, "wall_s": wall,
         "rows": [{**r, **s, "pass": passes(r, s)} for r, s in zip(rs, slim)]},
        indent=1, default=float) + "\n")
    md = ("# Fault estimator on the envelope\n\n`nice -n 10 .venv/bin/python "
          "studies/estimator_envelope.py`" + (" --quick" if ns.quick else "") +
          f" ({len(rs)} runs, {wall:.0f} s)\n\n## Summary\n\n" + summary(rs, slim) +
          "\n\n## Rows\n\n" + table(rs, slim) + "\n")
    (ns.out / "estimator.md").write_text(md)
    (ns.out / "estimator_compact.md").write_text(compact(rs, slim))
    figure(rs, results, ns.out / "estimator_alpha_hat.png")
    print(summary(rs, slim))
    print(f"written: {ns.out}/estimator.json, estimator.md, estimator_compact.md, "
          f"estimator_alpha_hat.png "
          f"({len(rs)} runs, {wall:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
