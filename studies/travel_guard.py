"""The travel guard's trade-off: comfort on random roads against the pothole's deflection.

The healthy LPV car (realistic configuration, nominal mode) with the guard's threshold
v_guard swept (c_guard = c0; "off": c_guard = 0), against the healthy passive c0 car on the
same road (J, README "Performance index J"): a pothole (4 cm deep, 0.6 m long, 50 km/h), a
train of five 5 cm bumps at 25 km/h, a 3 cm bump at 110 km/h, and ISO C at 30, 60 and
90 km/h. Road and sensor seeds 1-10 (the choice of the default; the envelope,
studies/fidelity_envelope.py, checks it on seeds 101-120). Monolithic reference loop
(synthesis.closed_loop), which the FMUs reproduce to 1e-9.

    nice -n 10 .venv/bin/python studies/travel_guard.py [--jobs 2] [--out results/travel_guard]

writes travel_guard.json, travel_guard.md (the table) and travel_guard.png (ISO comfort
against the pothole's J and peak deflection, one point per threshold).
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from fmus.core.model import TABLE1
from fmus.metrics import performance_index
from synthesis.artifact import load
from synthesis.closed_loop import metrics, simulate

ROOT = Path(__file__).resolve().parents[1]
SEEDS = tuple(range(1, 11))
GUARDS: dict[str, dict] = {"off": {"c_guard": 0.0},
                           **{f"{v:g}": {"v_guard": v} for v in (1.0, 0.8, 0.6, 0.5, 0.4, 0.3)}}
EVENTS = {"pothole": ({"profile": 1, "bump_height": -0.04, "bump_length": 0.6,
                       "speed": 50.0, "bump_start": 1.0}, 8.0),
          "bump train": ({"profile": 1, "bump_height": 0.05, "bump_length": 1.0,
                          "bump_count": 5, "bump_spacing": 10.0, "speed": 25.0,
                          "bump_start": 1.0}, 10.0),
          "bump 3 cm 110": ({"profile": 1, "bump_height": 0.03, "speed": 110.0,
                             "bump_start": 1.0}, 8.0)}


def roads() -> dict[str, tuple[dict, float, int]]:
    out = {f"{name} s{s}": (road, t_end, s) for name, (road, t_end) in EVENTS.items()
           for s in SEEDS[:2]}
    for v in (30.0, 60.0, 90.0):
        for s in SEEDS:
            out[f"ISO C {v:g} s{s}"] = ({"profile": 2, "road_class": 3, "seed": s,
                                         "speed": v}, 12.0, s)
    return out


def run(job: tuple[str, str | None]) -> tuple[str, str | None, dict]:
    name, guard = job
    road, t_end, seed = roads()[name]
    r = simulate(load(), mode="passive" if guard is None else "nominal", t_end=t_end,
                 config="realistic", road=road, fault={"alpha0": 1.0},
                 sensors={"seed": seed}, passive_c=TABLE1.c0 if guard is None else None,
                 law=None if guard is None else GUARDS[guard])
    return name, guard, metrics(r)


def _means(rows: dict[str, dict[str, float]]):
    def mean(prefix: str, key: str) -> float:
        return float(np.mean([p[key] for n, p in rows.items() if n.startswith(prefix)]))
    return mean


def table(results: list[tuple[str, str | None, dict]]) -> dict[str, dict[str, float]]:
    """Per threshold: the means over the seeds of J and its parts against c0."""
    ref = {name: m for name, g, m in results if g is None}
    out: dict[str, dict[str, float]] = {}
    for guard in GUARDS:
        rows = {name: performance_index(m, ref[name]) for name, g, m in results if g == guard}
        mean = _means(rows)
        out[guard] = {"iso_comfort": mean("ISO", "zs_ddot"), "iso_J": mean("ISO", "J"),
                      "pothole_J": mean("pothole", "J"), "pothole_zdef": mean("pothole", "zdef"),
                      "train_J": mean("bump train", "J"), "bump110_J": mean("bump 3 cm", "J")}
    return out


def figure(t: dict[str, dict[str, float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    x = [t[g]["iso_comfort"] for g in t]
    for ax, key, label in ((axes[0], "pothole_J", "pothole J / c0"),
                           (axes[1], "pothole_zdef", "pothole peak |zdef| / c0")):
        y = [t[g][key] for g in t]
        ax.plot(x, y, "o-")
        for g, xi, yi in zip(t, x, y):
            ax.annotate(f"{g}" + ("" if g == "off" else " m/s"), (xi, yi),
                        textcoords="offset points", xytext=(4, 4), fontsize=8)
        ax.axhline(1.02 if key == "pothole_J" else 1.0, color="grey", ls=":")
        ax.axvline(0.9, color="grey", ls=":")
        ax.set_xlabel("ISO C 30-90 km/h, 30 roads: RMS body acceleration / c0")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    fig.suptitle("Healthy LPV car: the travel guard's threshold v_guard (c_guard = c0)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "travel_guard")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    jobs = [(name, g) for name in roads() for g in (None, *GUARDS)]
    with ProcessPoolExecutor(a.jobs) as ex:
        results = list(ex.map(run, jobs, chunksize=4))
    t = table(results)
    (a.out / "travel_guard.json").write_text(json.dumps(t, indent=1))
    lines = ["| v_guard | ISO comfort / c0 | ISO J | pothole J | pothole peak zdef | "
             "train J | 3 cm 110 km/h J |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {g} | {r['iso_comfort']:.3f} | {r['iso_J']:.3f} | {r['pothole_J']:.3f} | "
              f"{r['pothole_zdef']:.3f} | {r['train_J']:.3f} | {r['bump110_J']:.3f} |"
              for g, r in t.items()]
    (a.out / "travel_guard.md").write_text("\n".join(lines) + "\n")
    figure(t, a.out / "travel_guard.png")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
