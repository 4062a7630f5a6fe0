"""Tune the gains of the baseline laws: one differential-evolution search per law.

Every candidate is scored by running the FMUs (the benchmark's systems: realistic
configuration, Sensors, estimator, the BaselineController without FTC, healthy damper) on
the training rows and taking the mean J against passive c0 on the same rows (docs/results.md,
"Performance index J"). The search: scipy.optimize.differential_evolution, seed 1,
popsize 5 per gain, maxiter 4, no polishing, Latin-hypercube start: the same budget per
gain for every law (5 n (4 + 1) runs of the training rows for n gains). The benchmark
(sweeps/benchmark.toml) judges the result on other rows (other road seed, other speeds).
The on-off laws (skyhook-onoff, ADD) have no gain to tune.

    nice -n 10 .venv/bin/python studies/tune_baselines.py [--out results/benchmark]
        [--laws skyhook lq ...]

writes OUT/tuning.json: per law the bounds, the best gains, their training J and the
number of evaluations; BaselineGains' defaults (fmus/core/baseline_laws.py) are its values.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

from fmus import metrics
from fmus.build import DEFAULT_OUT, build_all
from fmus.core.baseline_laws import LAW_IDS, BaselineGains
from master.engine.cosim import simulate
from master.engine.slave import SlavePool
from master.scenarios import overrides
from master.scenarios.modes import mode_system

STEP = 1e-3
# Training rows (start values, stop): seed 1 and a speed the benchmark does not use.
TRAINING = (
    ("bump 3 cm, 50 km/h", {"road.profile": 1, "road.bump_height": 0.03,
                            "road.speed": 50.0}, 6.0),
    ("ISO C, 60 km/h, seed 1", {"road.profile": 2, "road.road_class": 3, "road.seed": 1,
                                "road.speed": 60.0}, 12.0),
)
# The search space per law: (gain, low, high, log10 scale).
SPACE = {
    "skyhook": (("c_sky", 0.0, 20000.0, False),),
    "groundhook": (("c_gnd", 0.0, 5000.0, False),),
    "hybrid": (("c_hyb", 0.0, 20000.0, False), ("beta", 0.0, 1.0, False)),
    "sh-add": (("f_mix", 0.3, 6.0, False),),
    "lq": (("lq_acc", -2.0, 2.0, True), ("lq_tyre", -9.0, -2.0, True),
           ("lq_zdef", -1.0, 5.0, True)),
}
DE = {"seed": 1, "popsize": 5, "maxiter": 4, "polish": False, "tol": 0.0,
      "init": "latinhypercube"}


def _run(pool: SlavePool, mode: str, params: dict, stop: float) -> dict:
    system = mode_system(mode, DEFAULT_OUT, "realistic")
    overrides.apply(system, params)
    return metrics.run_metrics(simulate(system, stop, STEP, pool=pool))


def gains_of(law: str, z) -> dict[str, float]:
    return {name: float(10.0**v if log else v)
            for (name, _, _, log), v in zip(SPACE[law], z)}


def score(pool: SlavePool, law: str, gains: dict, refs: list[dict]) -> float:
    """Mean J over the training rows of the law with these gains (healthy, no FTC)."""
    js = []
    for (_, params, stop), ref in zip(TRAINING, refs):
        p = dict(params, **{f"controller.{k}": v for k, v in gains.items()})
        js.append(metrics.performance_index(_run(pool, law, p, stop), ref)["J"])
    return float(np.mean(js))


def tune(pool: SlavePool, law: str, refs: list[dict]) -> dict:
    space = SPACE[law]
    count = [0]

    def f(z) -> float:
        count[0] += 1
        return score(pool, law, gains_of(law, z), refs)

    t0 = time.perf_counter()
    res = differential_evolution(f, [(lo, hi) for _, lo, hi, _ in space], **DE)
    default = {name: getattr(BaselineGains(), name) for name, *_ in space}
    return {"gains": gains_of(law, res.x), "training_J": float(res.fun),
            "evaluations": count[0], "wall_time": time.perf_counter() - t0,
            "bounds": {name: [lo, hi, "log10" if log else "linear"]
                       for name, lo, hi, log in space},
            "untuned": {"gains": default, "training_J": score(pool, law, default, refs)}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/benchmark"))
    ap.add_argument("--laws", nargs="+", default=list(SPACE), choices=list(SPACE))
    args = ap.parse_args()
    build_all(DEFAULT_OUT)
    pool = SlavePool()
    try:
        refs = [_run(pool, "passive-c0", params, stop) for _, params, stop in TRAINING]
        onoff = {law: score(pool, law, {}, refs) for law in LAW_IDS if law not in SPACE}
        path = args.out / "tuning.json"
        doc = json.loads(path.read_text()) if path.is_file() else {}
        doc.update(search=dict(DE, method="scipy.optimize.differential_evolution"),
                   training=[{"row": name, "set": params, "stop": stop}
                             for name, params, stop in TRAINING],
                   untunable={law: {"training_J": j} for law, j in onoff.items()})
        doc.setdefault("laws", {})
        for law in args.laws:
            doc["laws"][law] = tune(pool, law, refs)
            print(law, json.dumps(doc["laws"][law]), flush=True)
            args.out.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
    finally:
        pool.close()


if __name__ == "__main__":
    main()
