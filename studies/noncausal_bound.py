"""How far each causal law is from what the hardware allows: non-causal optima with the
road known in advance.

Two numbers per row, both on the quarter car of eq. (1) (Table 1) discretised exactly
(zero-order hold of the damper force and the road height over h):

* ``J_active``, a lower bound on every damper law, causal or not: the performance index J
  minimised over any force sequence (an active actuator with the whole road known). J is
  convex in the trajectory (RMS values and a peak), so this is one SOCP (cvxpy + Clarabel).
* ``J_semi``, what the leaking semi-active damper itself can reach with the road known: the
  force constrained to alpha D(zdef_dot) (eq. 3, Fig. 2-3). That set is not convex in
  (force, deflection rate); sequential convex programming fixes the deflection rate of the
  previous iterate, solves the SOCP with the force in alpha D of it, turns the solution
  into a damping-coefficient schedule c_k in [alpha c_min, alpha c_max] and re-simulates the
  plant core (fmus.core.quarter_car, the FMU's code) with F_req = c_k zdef_dot_k. Every
  iterate is thus a feasible semi-active run; ``J_semi`` is the best one (an achievable J,
  an upper bound on the semi-active optimum, not a lower one).

The causal laws (LPV nominal, LPV-FTC) run in the reference loop (synthesis.closed_loop,
paper configuration: the FMUs reproduce it to 1e-9). J is fmus.metrics.performance_index
against the healthy passive c0 car on the same road.

    .venv/bin/python studies/noncausal_bound.py [--out results/noncausal_bound]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import cvxpy as cp
import numpy as np
from scipy.linalg import expm

from fmus.core.model import TABLE1, QuarterCarParameters, state_space
from fmus.core.quarter_car import QuarterCar
from fmus.metrics import performance_index, signal_metrics
from synthesis import artifact as art_io
from synthesis.closed_loop import road_function, simulate

H = 1e-3


@dataclass(frozen=True)
class Row:
    """One road and one constant fault: the paper's bump by default."""

    name: str
    alpha: float
    road: dict | None = None  # RoadProfile start values; None: the paper's 3 cm bump
    t_end: float = 6.0


ROWS = (Row("bump 3 cm, 30 km/h, healthy", 1.0), Row("bump 3 cm, 30 km/h, alpha 0.5", 0.5),
        Row("ISO C seed 1, 60 km/h, healthy", 1.0,
            {"profile": 2, "road_class": 3, "speed": 60.0, "seed": 1}, 4.0),
        Row("ISO C seed 1, 60 km/h, alpha 0.5", 0.5,
            {"profile": 2, "road_class": 3, "speed": 60.0, "seed": 1}, 4.0))


def road_samples(row: Row, n: int) -> np.ndarray:
    """zr at t_k = k h, k = 0..n: the RoadProfile FMU's road (its core's functions)."""
    road = road_function(row.road or {})
    return np.array([road(k * H)[0] for k in range(n + 1)])


def discrete_model(p: QuarterCarParameters, h: float):
    """x_{k+1} = Ad x_k + bF F_k + br zr_k, x = (zs, zs_dot, zus, zus_dot), exact ZOH of
    eq. (4) with no damper in A (c = 0): the force F is the whole damper."""
    ss = state_space(p, c=0.0)
    B = np.hstack([ss.B2, ss.B1])
    M = expm(np.block([[ss.A, B], [np.zeros((2, 6))]]) * h)
    return M[:4, :4], M[:4, 4], M[:4, 5]


def _problem(zr: np.ndarray, ref: dict, p: QuarterCarParameters, X, F) -> tuple[list, object]:
    """The dynamics constraints and J of a force expression ``F`` (kN) over the states
    ``X`` (mm, mm/s), both cvxpy expressions: the convex core of both optimisations."""
    n = zr.size - 1
    Ad, bF, br = discrete_model(p, H)
    cons = [X[0] == 0,
            X[1:].T == Ad @ X[:-1].T + np.outer(bF * 1e6, np.ones(1)) @ cp.reshape(
                F, (1, n), order="C") + np.outer(br * 1e3, zr[:-1])]
    zdef = X[:-1, 0] - X[:-1, 2]
    acc = (-p.ks * 1e-3 * zdef - 1e3 * F) / p.ms
    tyre = p.kt * (1e-3 * X[:-1, 2] - zr[:-1])
    J = (cp.norm(acc, 2) / np.sqrt(n) / ref["rms_zs_ddot"]
         + 1e-3 * cp.norm(X[:, 0] - X[:, 2], "inf") / ref["peak_zdef"]
         + cp.norm(tyre, 2) / np.sqrt(n) / ref["rms_F_tire"]) / 3.0
    return cons, J


def _solve(cons: list, J, what: str) -> float:
    prob = cp.Problem(cp.Minimize(J), cons)
    prob.solve(solver=cp.CLARABEL)
    if prob.status not in ("optimal", "optimal_inaccurate"):
        raise RuntimeError(f"{what}: solver status {prob.status}")
    return float(prob.value)


def plant_run(F_of, zr: np.ndarray, alpha: float, p: QuarterCarParameters = TABLE1) -> dict:
    """The plant core stepped at H with F_req_k = F_of(k, zdef_dot_k); its signals."""
    plant = QuarterCar(p)
    n = zr.size - 1
    out = {k: np.empty(n + 1) for k in ("zs", "zus", "zdef", "zs_ddot", "F_tire")}
    for k in range(n + 1):
        zs, vs, zus, vus = plant.x
        F = F_of(k, vs - vus) if k < n else 0.0
        acc, _ = plant.accelerations(zr[k], F, alpha)
        out["zs"][k], out["zus"][k], out["zdef"][k] = zs, zus, zs - zus
        out["zs_ddot"][k], out["F_tire"][k] = acc, p.kt * (zus - zr[k])
        if k < n:
            plant.step(H, zr[k], (zr[k + 1] - zr[k]) / H, F, alpha)
    out["t"] = np.arange(n + 1) * H
    return out


def metrics(sig: dict) -> dict:
    return signal_metrics(sig["t"], sig["zs"], sig["zus"], sig["zdef"], sig["zs_ddot"],
                          sig["F_tire"])


def optimum(zr: np.ndarray, ref: dict, p: QuarterCarParameters, bounds=None):
    """min J over the force sequence (``bounds``: per-step (lo, hi) arrays in N, or free).
    Solved in mm and kN (Clarabel fails on the problem in m and N)."""
    n = zr.size - 1
    X, F = cp.Variable((n + 1, 4)), cp.Variable(n)  # mm, mm/s; kN
    cons, J = _problem(zr, ref, p, X, F)
    if bounds is not None:
        cons += [F >= bounds[0] * 1e-3, F <= bounds[1] * 1e-3]
    value = _solve(cons, J, "non-causal optimum")
    return value, 1e3 * np.asarray(F.value), 1e-3 * np.asarray(X.value)


def coefficient_step(zr: np.ndarray, ref: dict, p: QuarterCarParameters, c_bar: np.ndarray,
                     v_bar: np.ndarray, alpha: float, radius: float) -> np.ndarray:
    """One convex step of the semi-active problem: the delivered force c_k v_k linearised
    at (c_bar, v_bar [m/s]), c_k in [alpha c_min, alpha c_max] and within ``radius`` of
    c_bar (N.s/m). Solved in mm, kN and kN.s/m."""
    n = zr.size - 1
    X, c = cp.Variable((n + 1, 4)), cp.Variable(n)  # mm, mm/s; kN.s/m
    cb = c_bar * 1e-3
    v = X[:-1, 1] - X[:-1, 3]  # mm/s
    F = cp.multiply(1e-3 * cb, v) + cp.multiply(v_bar, c - cb)  # kN (v_bar in m/s)
    cons, J = _problem(zr, ref, p, X, F)
    cons += [c >= alpha * p.c_min * 1e-3, c <= alpha * p.c_max * 1e-3,
             cp.abs(c - cb) <= radius * 1e-3]
    _solve(cons, J, "semi-active step")
    return 1e3 * np.asarray(c.value)


def replay(c: np.ndarray, zr: np.ndarray, alpha: float, p: QuarterCarParameters) -> dict:
    """The plant core with the delivered-coefficient schedule c (F_req = c_k v_k / alpha:
    the leaking damper delivers alpha proj_D(F_req) = c_k v_k)."""
    return plant_run(lambda k, v: c[k] * v / alpha, zr, alpha, p)


def semi_active(zr: np.ndarray, ref: dict, alpha: float, p: QuarterCarParameters,
                c_start: np.ndarray, iterations: int) -> tuple[float, list[float]]:
    """Sequential convex programming with a trust region (module doc), from the schedule
    ``c_start``; a step is kept only if the re-simulated plant's J decreases (a rejected or
    numerically failed step halves the trust region). Returns the
    best J and the J of every kept schedule."""
    lo, hi = alpha * p.c_min, alpha * p.c_max
    c = np.clip(c_start, lo, hi)
    sig = replay(c, zr, alpha, p)
    J = performance_index(metrics(sig), ref)["J"]
    history, radius = [J], 0.5 * (hi - lo)
    for _ in range(iterations):
        v_bar = np.gradient(sig["zdef"], H)[:-1]  # m/s
        try:
            c_try = np.clip(coefficient_step(zr, ref, p, c, v_bar, alpha, radius), lo, hi)
        except (cp.error.SolverError, RuntimeError):  # a numerically failed step: smaller
            radius *= 0.5
            continue
        sig_try = replay(c_try, zr, alpha, p)
        J_try = performance_index(metrics(sig_try), ref)["J"]
        if J_try < J:
            c, sig, J = c_try, sig_try, J_try
            history.append(J)
        else:
            radius *= 0.5
    return float(J), history


def delivered_coefficients(run: dict, alpha: float, p: QuarterCarParameters) -> np.ndarray:
    """c_k = F_sa / zdef_dot of a causal run (alpha c0 where the damper stands still)."""
    v = run["zs_dot"] - run["zus_dot"]
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(np.abs(v) > 1e-4, run["F_sa"] / v, alpha * p.c0)
    return c[:-1]


@dataclass
class Result:
    row: str
    alpha: float
    J_active: float
    J_semi: float
    J_semi_iterates: list[float]
    J_nominal: float
    J_ftc: float
    J_lpv_healthy: float


def causal(row: Row, mode: str, alpha: float) -> dict:
    return simulate(art_io.load(), alpha=alpha, mode=mode, h=H, t_end=row.t_end, road=row.road)


def causal_J(run: dict, ref: dict) -> float:
    m = signal_metrics(run["t"], run["zs"], run["zus"], run["zdef"], run["zs_ddot"],
                       run["F_tire"])
    return performance_index(m, ref)["J"]


def study(rows=ROWS, iterations: int = 10) -> list[Result]:
    out = []
    for row in rows:
        n = int(round(row.t_end / H))
        zr = road_samples(row, n)
        ref = metrics(plant_run(lambda k, v: TABLE1.c0 * v, zr, 1.0))
        J_active, _, _ = optimum(zr, ref, TABLE1)
        ftc = causal(row, "ftc", row.alpha)
        J_semi, hist = semi_active(zr, ref, row.alpha, TABLE1,
                                   delivered_coefficients(ftc, row.alpha, TABLE1), iterations)
        out.append(Result(row.name, row.alpha, J_active, J_semi, hist,
                          causal_J(causal(row, "nominal", row.alpha), ref), causal_J(ftc, ref),
                          causal_J(causal(row, "nominal", 1.0), ref)))
        r = out[-1]
        print(f"{row.name}: J_active {r.J_active:.3f}, J_semi {r.J_semi:.3f} (from the FTC "
              f"schedule replayed, {hist[0]:.3f}), LPV nominal {r.J_nominal:.3f}, LPV-FTC "
              f"{r.J_ftc:.3f}, healthy LPV {r.J_lpv_healthy:.3f}", flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/noncausal_bound")
    ap.add_argument("--iterations", type=int, default=10)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = study(iterations=args.iterations)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "noncausal_bound.json").write_text(
        json.dumps({"h": H, "wall_s": time.perf_counter() - t0,
                    "rows": [asdict(r) for r in res]}, indent=2) + "\n")
    print(f"written {out / 'noncausal_bound.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
