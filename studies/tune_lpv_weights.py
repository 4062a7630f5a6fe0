"""Tune the LPV design's weighting filters by differential evolution, like the baselines.

The same search as studies/tune_baselines.py (scipy differential_evolution, seed 1,
popsize 5 per gain, maxiter 4, no polishing) over four weights of synthesis/weights.py
(kzs, kzt, kzdef in log10 over +-0.7 decade around the committed values, fzdef in
[0.2, 1.5] Hz). Every candidate is synthesised (LMI 18 at the two rho vertices with a
common P, synthesis.pipeline.design_lmi); a candidate whose LMI is not solved to
``optimal`` is not certified and scores 10. A certified candidate is scored on the
baselines' training rows (the 3 cm bump at 50 km/h, ISO C seed 1 at 60 km/h for 12 s,
healthy, LPV nominal, realistic configuration) by its mean J against passive c0, with the
in-process loop of studies/controller_study.py (the product cores the FMUs wrap; on these
rows its J is within 0.1 % of the FMUs').

The best candidate and the committed weights are then judged on held-out rows of the
benchmark (sweeps/benchmark.toml: the 3 cm bump at 30 and 110 km/h, healthy and alpha =
0.5; ISO C on road seeds 101-104 at 30, 60 and 90 km/h for 12 s, alpha 1, 0.5, 0.3),
nominal and FTC with the true alpha (the estimator is not in this loop). Nothing replaces
synthesis/artifact.json here.

    nice -n 10 .venv/bin/python studies/tune_lpv_weights.py [--out results/benchmark]

writes OUT/lpv_weight_tuning.json.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from controller_study import J, simulate
from scipy.optimize import differential_evolution

from synthesis import pipeline
from synthesis.weights import DEFAULT_WEIGHTS, Weights

P_LOG = 0.7  # decades either side of the committed gain
SPACE = (("kzs", True), ("kzt", True), ("kzdef", True), ("fzdef", False))
BOUNDS = [(math.log10(getattr(DEFAULT_WEIGHTS, n)) - P_LOG,
           math.log10(getattr(DEFAULT_WEIGHTS, n)) + P_LOG) if log else (0.2, 1.5)
          for n, log in SPACE]
DE = {"seed": 1, "popsize": 5, "maxiter": 4, "polish": False, "tol": 0.0,
      "init": "latinhypercube"}
TRAINING = (dict(road="bump", height=0.03, speed=50),
            dict(road="iso", cls="C", speed=60, seed=1, stop=12.0))
HELD_OUT = ([dict(road="bump", height=0.03, speed=v, alpha=a) for v in (30, 110)
             for a in (1.0, 0.5)]
            + [dict(road="iso", cls="C", speed=v, seed=s, alpha=a, stop=12.0)
               for v in (30, 60, 90) for s in (101, 102, 103, 104) for a in (1.0, 0.5, 0.3)])
UNCERTIFIED = 10.0


def weights_of(z) -> Weights:
    return replace(DEFAULT_WEIGHTS, **{n: float(10.0**v if log else v)
                                       for (n, log), v in zip(SPACE, z)})


def design(w: Weights):
    """The controller design of ``w``, or None if its LMI is not solved to optimal."""
    try:
        lmi = pipeline.design_lmi(_p(), w, caps=())
    except Exception:  # a solver failure: not certified
        return None
    if str(lmi.status).lower() != "optimal":
        return None
    return pipeline.controller_design(_p(), w, lmi.K0, lmi.K1, lmi.gamma)


def _p():
    from fmus.core.model import TABLE1

    return TABLE1


def training_score(d) -> float:
    return float(np.mean([J(simulate(r, ("lpv", "nominal"), d, config="realistic"), r)
                          for r in TRAINING]))


def held_out(d) -> dict:
    out = {}
    for mode in ("nominal", "ftc"):
        js = [J(simulate(r, ("lpv", mode), d, config="realistic"), r) for r in HELD_OUT]
        faulty = [j for j, r in zip(js, HELD_OUT) if r["alpha"] < 1.0]
        out[mode] = {"mean_J": float(np.mean(js)), "mean_J_faulty": float(np.mean(faulty)),
                     "J": js}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/benchmark"))
    args = ap.parse_args()
    log = []

    def f(z) -> float:
        w = weights_of(z)
        d = design(w)
        s = UNCERTIFIED if d is None else training_score(d)
        log.append({"weights": {n: getattr(w, n) for n, _ in SPACE}, "certified": d is not None,
                    "training_J": s})
        print(len(log), json.dumps(log[-1]), flush=True)
        return s

    t0 = time.perf_counter()
    res = differential_evolution(f, BOUNDS, **DE)
    wall = time.perf_counter() - t0
    best = weights_of(res.x)
    committed = design(DEFAULT_WEIGHTS)
    tuned = design(best)
    doc = {"search": dict(DE, method="scipy.optimize.differential_evolution"),
           "space": {n: f"log10 +-{P_LOG:g} decade" if log else [0.2, 1.5]
                     for n, log in SPACE},
           "evaluations": len(log), "wall_time": wall,
           "certified": sum(e["certified"] for e in log),
           "best": {"weights": {n: getattr(best, n) for n, _ in SPACE},
                    "training_J": float(res.fun)},
           "committed": {"weights": {n: getattr(DEFAULT_WEIGHTS, n) for n, _ in SPACE},
                         "training_J": training_score(committed)},
           "held_out_rows": HELD_OUT,
           "held_out": {"committed": held_out(committed), "tuned": held_out(tuned)},
           "candidates": log}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "lpv_weight_tuning.json").write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps({k: doc[k] for k in ("best", "committed", "held_out")}, indent=1))


if __name__ == "__main__":
    main()
