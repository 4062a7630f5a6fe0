"""The estimator and the FTC law on independent roads and declared sensors, in process.

The acceptance figures of the envelope re-cut (README "Results: independent roads and
declared sensors") on the monolithic reference loop (synthesis/closed_loop.py, which the
FMUs reproduce to 1e-9; the FMU sweep is ``sweeps/envelope.toml``), realistic configuration,
1 ms, road and sensor seeds 101-120 (the estimator and the law were tuned on 1-20):

* standstill: a flat road for 20 s, healthy and alpha 0.5, every sensor specification;
* sensors: ISO C at 60 km/h, 3 seeds, healthy and alpha 0.5, each specification
  (declared x1, height 0.3 / 0.5 / 1 mm, x2, x5; undeclared x2, x5; a 0.05 m/s2 bias on
  either accelerometer; quantised) (15 s runs);
* roads: ISO C at 30, 60, 90 km/h, 20 seeds, healthy, alpha 0.5 / 0.3, a ramp 1 -> 0.4
  over 5-10 s (12 s runs); faults: the same roads' first 5 seeds with alpha 0.7 and a step
  1 -> 0.5 at 10 s (15 s runs);
* events: a pothole (4 cm deep, 0.6 m, 50 km/h), five 5 cm bumps (1 m long, 10 m apart)
  at 25 km/h, a 3 cm bump at 110 km/h;
* loads: sprung mass 0.8 and 1.25 x nominal on ISO C at 30 and 90 km/h.

Modes: ftc, nominal, oracle (the FTC law fed the true alpha) and the healthy passive c0 car
(J's reference, README "Performance index J").

    nice -n 10 .venv/bin/python studies/fidelity_envelope.py [--jobs 2] [--groups a,b]
        [--out results/envelope/fidelity]

writes GROUP.json (every run's figures) per group and fidelity.md (the checks and misses).
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from fmus.core.model import TABLE1
from fmus.core.sensors import DEFAULT_SIGMA
from synthesis.artifact import load
from synthesis.closed_loop import metrics, simulate

ROOT = Path(__file__).resolve().parents[1]
SEEDS = tuple(range(101, 121))
DECLARED = {"x1": {}, "height 0.3 mm": {"sigma_zdef": 3e-4},
            "height 0.5 mm": {"sigma_zdef": 5e-4}, "height 1 mm": {"sigma_zdef": 1e-3},
            "x2": {f"sigma_{c}": 2 * s for c, s in DEFAULT_SIGMA.items()},
            "x5": {f"sigma_{c}": 5 * s for c, s in DEFAULT_SIGMA.items()}}
UNDECLARED = {"x2 undeclared": {"noise_factor": 2.0}, "x5 undeclared": {"noise_factor": 5.0}}
OTHER = {"bias body 0.05": {"bias_zs_ddot": 0.05}, "bias wheel 0.05": {"bias_zus_ddot": 0.05},
         "quantised": {"q_zdef": 1e-4, "q_zs_ddot": 0.01, "q_zus_ddot": 0.01}}
SENSORS = {**DECLARED, **UNDECLARED, **OTHER}
FAULTS = {"1": {"alpha0": 1.0}, "0.7": {"alpha0": 0.7}, "0.5": {"alpha0": 0.5},
          "0.3": {"alpha0": 0.3},
          "step": {"shape": 2, "alpha0": 1.0, "alpha1": 0.5, "t0": 10.0},
          "ramp": {"shape": 3, "alpha0": 1.0, "alpha1": 0.4, "t0": 5.0, "t1": 10.0}}
EVENTS = {"pothole 50": {"profile": 1, "bump_height": -0.04, "bump_length": 0.6,
                         "speed": 50.0},
          "bump train 25": {"profile": 1, "bump_height": 0.05, "bump_length": 1.0,
                            "bump_count": 5, "bump_spacing": 10.0, "speed": 25.0},
          "bump 3 cm 110": {"profile": 1, "bump_height": 0.03, "speed": 110.0}}


def iso(speed: float, seed: int, cls: int = 3) -> dict:
    return {"profile": 2, "road_class": cls, "seed": seed, "speed": speed}


def _rows(group: str, road: dict, seed: int, t_end: float, faults, sensors="x1",
          load=1.0, modes=("ftc", "nominal", "oracle"), reference=True) -> list[dict]:
    base = {"group": group, "road": road, "seed": seed, "t_end": t_end, "sensors": sensors,
            "load": load}
    out = [{**base, "fault": "1", "mode": "passive"}] if reference else []
    for f in faults:
        for m in modes:
            if m == "oracle" and f == "1":
                continue  # the oracle of a healthy car is FTC with alpha 1: nominal
            out.append({**base, "fault": f, "mode": m})
    return out


def rows(groups: list[str]) -> list[dict]:
    out: list[dict] = []
    flat = {"profile": 1, "bump_height": 0.0, "speed": 30.0}
    if "standstill" in groups:
        for s in SEEDS[:5]:
            for spec in SENSORS:
                out += _rows("standstill", flat, s, 20.0, ("1", "0.5"), spec,
                             modes=("ftc",), reference=False)  # no motion: no J
    if "sensors" in groups:
        for s in SEEDS[:3]:
            for spec in SENSORS:
                out += _rows("sensors", iso(60.0, s), s, 15.0, ("1", "0.5"), spec)
    if "events" in groups:
        for name, road in EVENTS.items():
            for s in SEEDS[:2]:
                out += _rows("events", {**road, "bump_start": 1.0}, s, 8.0 if "train" not in
                             name else 10.0, ("1", "0.7", "0.5", "0.3"))
    if "loads" in groups:
        for mass in (0.8, 1.25):
            for v in (30.0, 90.0):
                for s in SEEDS[:3]:
                    out += _rows("loads", iso(v, s), s, 15.0, ("1", "0.5"), load=mass)
    if "faults" in groups:  # the main axis' other faults, on its first five seeds
        for v in (30.0, 60.0, 90.0):
            for s in SEEDS[:5]:
                out += _rows("faults", iso(v, s), s, 15.0, ("0.7", "step"))
    if "roads" in groups:  # the main axis (0.7 and the step: group "faults")
        for v in (30.0, 60.0, 90.0):
            for s in SEEDS:
                out += _rows("roads", iso(v, s), s, 12.0, ("1", "0.5", "0.3", "ramp"))
    return out


def run(row: dict) -> dict:
    """One run: J (against the healthy passive c0 car of the same road, computed later),
    its parts and the estimator's figures."""
    art = load()
    sensors = {"seed": row["seed"], **SENSORS[row["sensors"]]}
    mode = row["mode"]
    fault = {"alpha0": 1.0} if mode == "passive" else FAULTS[row["fault"]]
    t0 = time.perf_counter()
    r = simulate(art, mode=mode, t_end=row["t_end"], config="realistic", road=row["road"],
                 fault=fault, sensors=sensors,
                 plant_p=replace(TABLE1, ms=TABLE1.ms * row["load"]),
                 passive_c=TABLE1.c0 if mode == "passive" else None)
    m = metrics(r)
    ah = r["alpha_hat"]
    out = {**row, "metrics": {k: m[k] for k in ("rms_zs_ddot", "peak_zdef", "rms_F_tire")},
           "wall": time.perf_counter() - t0}
    if mode != "passive":
        alpha = r["alpha"]
        half = r["t"] >= row["t_end"] / 2
        out.update(ah_min=float(ah.min()), ah_frac09=float(np.mean(ah >= 0.9)),
                   ah_mae2=float(np.mean(np.abs(ah[half] - alpha[half]))),
                   match=float(np.mean(r["sensors_match"])),
                   match_end=float(r["sensors_match"][-1]),
                   ratio_end=float(r["noise_ratio"][-1]))
    return out


def _key(r: dict, **change) -> tuple:
    r = {**r, **change}
    return (r["group"], json.dumps(r["road"], sort_keys=True), r["seed"], r["sensors"],
            r["load"], r["fault"], r["mode"])


def with_j(runs: list[dict]) -> list[dict]:
    """Every run with J against the healthy passive c0 run of its road, seed and load."""
    from fmus.metrics import performance_index

    by = {_key(r): r for r in runs}
    out = []
    for r in runs:
        ref = by.get(_key(r, mode="passive", fault="1", sensors="x1"))
        if ref is None:
            ref = by.get(_key(r, mode="passive", fault="1"))
        if r["mode"] != "passive" and ref is not None:
            r = {**r, "J": performance_index(r["metrics"], ref["metrics"])["J"]}
        out.append(r)
    return out


def _name(r: dict) -> str:
    road = r["road"]
    where = (f"ISO {'ABCD'[road['road_class'] - 1]} {road['speed']:g}" if road["profile"] == 2
             else f"bump {road['bump_height'] * 100:g} cm x{road.get('bump_count', 1)} "
             f"{road['speed']:g}")
    return f"{r['group']}: {where} s{r['seed']} {r['sensors']} load {r['load']:g} " \
        f"fault {r['fault']}"


def checks(runs: list[dict]) -> list[str]:
    """The acceptance figures as markdown lines: counts, worst values, every miss."""
    runs = with_j(runs)
    by = {_key(r): r for r in runs}
    lines = []

    def report(title: str, rows: list, ok, value, fmt: str, high_is_bad: bool = False
               ) -> None:
        miss = [r for r in rows if not ok(r)]
        worst = (max if high_is_bad else min)(rows, key=value) if rows else None
        lines.append(f"- **{title}**: {len(rows) - len(miss)} of {len(rows)} rows pass"
                     + (f"; worst {fmt.format(value(worst))} ({_name(worst)})" if worst else ""))
        lines.extend(f"  - miss: {_name(r)}: {fmt.format(value(r))}" for r in miss[:12])
        if len(miss) > 12:
            lines.append(f"  - ... and {len(miss) - 12} more")

    lpv = [r for r in runs if r["mode"] in ("ftc", "nominal")]
    healthy = [r for r in lpv if r["fault"] == "1"]
    declared = [r for r in healthy if r["sensors"] in DECLARED or r["sensors"] in OTHER]
    report("healthy, declared sensors: alpha_hat >= 0.9 for >= 99 % and never < 0.7",
           declared, lambda r: r["ah_frac09"] >= 0.99 and r["ah_min"] >= 0.7,
           lambda r: (round(r["ah_frac09"], 4), round(r["ah_min"], 3)), "{} (fraction >= 0.9, min)")
    undeclared = [r for r in healthy if r["sensors"] in UNDECLARED]
    report("healthy, undeclared noise: never < 0.5", undeclared,
           lambda r: r["ah_min"] >= 0.5, lambda r: round(r["ah_min"], 3), "{}")
    report("undeclared noise: sensors_match = 0 at the end of the run", [
        r for r in lpv if r["sensors"] in UNDECLARED], lambda r: r["match_end"] == 0.0,
        lambda r: r["match_end"], "{:.0f}", True)
    report("declared sensors: sensors_match = 1 for >= 99 % of the run", [
        r for r in lpv if r["sensors"] in DECLARED], lambda r: r["match"] >= 0.99,
        lambda r: r["match"], "{:.4f}")
    const = [r for r in lpv if r["fault"] in ("0.7", "0.5", "0.3") and r["sensors"] in
             DECLARED and r["mode"] == "ftc" and r["group"] != "standstill"]  # nothing moves
    report("faulty, declared: |alpha_hat - alpha| over the second half <= 0.03", const,
           lambda r: r["ah_mae2"] <= 0.03, lambda r: r["ah_mae2"], "{:.4f}", True)
    harm = [(r, by[_key(r, mode="nominal")]) for r in runs if r["mode"] == "ftc" and
            r["fault"] != "1" and "J" in r and _key(r, mode="nominal") in by]
    report("faulty: J_FTC <= 1.005 J_nominal", [dict(r, ratio=r["J"] / n["J"]) for r, n in
                                                harm], lambda r: r["ratio"] <= 1.005,
           lambda r: r["ratio"], "J_FTC / J_nominal = {:.4f}", True)
    oracle = [(r, by[_key(r, mode="oracle")]) for r, _ in harm if _key(r, mode="oracle") in by]
    report("faulty, the law alone (oracle): J_oracle <= 1.005 J_nominal",
           [dict(o, ratio=o["J"] / by[_key(o, mode="nominal")]["J"]) for _, o in oracle],
           lambda r: r["ratio"] <= 1.005, lambda r: r["ratio"], "{:.4f}", True)
    pairs = [(r, by[_key(r, mode="nominal")]) for r in healthy if r["mode"] == "ftc" and
             "J" in r and _key(r, mode="nominal") in by]
    report("healthy: FTC within 1 % of nominal", [dict(r, ratio=r["J"] / n["J"]) for r, n in
                                                 pairs], lambda r: abs(r["ratio"] - 1) <= 0.01,
           lambda r: abs(r["ratio"] - 1), "|J_FTC / J_nominal - 1| = {:.4f}", True)
    return lines + _bias_and_events(runs, by)


def _bias_and_events(runs: list[dict], by: dict) -> list[str]:
    lines = []
    for spec in ("bias body 0.05", "bias wheel 0.05"):
        d = [abs(r["J"] / by[_key(r, sensors="x1")]["J"] - 1) for r in runs
             if r["sensors"] == spec and "J" in r and _key(r, sensors="x1") in by]
        if d:
            lines.append(f"- **{spec} m/s2**: |J / J(x1) - 1| max {max(d):.4f}, median "
                         f"{float(np.median(d)):.4f} over {len(d)} runs (limit 0.01)")
    for r in runs:
        if r["group"] == "events" and r["mode"] == "nominal" and r["fault"] == "1":
            lines.append(f"- healthy LPV on {_name(r)}: J = {r['J']:.3f} x c0 (limit 1.02)")
    rec = []
    for r in runs:
        if r["mode"] != "ftc" or r["fault"] == "1" or "J" not in r:
            continue
        n, h = by.get(_key(r, mode="nominal")), by.get(_key(r, mode="nominal", fault="1"))
        o = by.get(_key(r, mode="oracle"))
        if n and h and o and n["J"] - h["J"] > 1e-3:
            gap = n["J"] - h["J"]
            rec.append(((n["J"] - r["J"]) / gap, (n["J"] - o["J"]) / gap, r))
    miss = [x for x in rec if x[0] < 0.5]
    both = [x for x in miss if x[1] < 0.5]
    lines.append(f"- **recovery >= half the gap** (gap J_nominal - J_healthy > 0.001): "
                 f"{len(rec) - len(miss)} of {len(rec)} rows; of the {len(miss)} misses "
                 f"the oracle misses {len(both)}")
    lines.extend(f"  - miss: {_name(r)}: FTC {a:.2f}, oracle {b:.2f}" for a, b, r in
                 [x for x in miss if x[1] >= 0.5][:12])
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--groups", default="standstill,sensors,events,loads,faults,roads")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "envelope" / "fidelity")
    ap.add_argument("--report", action="store_true", help="only write fidelity.md from the "
                    "groups' JSON already in --out")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    for g in [] if a.report else a.groups.split(","):
        todo = rows([g])
        t0 = time.perf_counter()
        with ProcessPoolExecutor(a.jobs) as ex:
            done = list(ex.map(run, todo, chunksize=4))
        (a.out / f"{g}.json").write_text(json.dumps(done, indent=1))
        print(f"{g}: {len(done)} runs, {time.perf_counter() - t0:.0f} s", flush=True)
    runs = [r for f in sorted(a.out.glob("*.json")) for r in json.loads(f.read_text())]
    groups = sorted({r["group"] for r in runs})
    text = [f"# Fidelity envelope ({len(runs)} runs: {', '.join(groups)})", ""] + checks(runs)
    (a.out / "fidelity.md").write_text("\n".join(text) + "\n")
    print("\n".join(text))


if __name__ == "__main__":
    main()
