"""Monolithic closed-loop simulation (no FMUs): road + plant + estimator + controller cores.

Same sampled-data structure as a Gauss-Seidel co-simulation in the order plant ->
estimator -> controller at step h: over [t_k, t_k+1] the plant is stepped with the held
F_req(t_k); the estimator is then stepped with the plant's new outputs y(t_k+1) and the held
F_req(t_k); the controller with x(t_k+1) and alpha_hat(t_k+1); its output F_req(t_k+1) is
held over the next step. Passive runs request F_req = c zdef_dot.
"""

from __future__ import annotations

import math

import numpy as np

from fmus.core.fafe import FafeEstimator
from fmus.core.lpv_controller import DEFAULT_MU, LpvController
from fmus.core.model import TABLE1, QuarterCarParameters
from fmus.core.quarter_car import QuarterCar
from fmus.core.road import bump


def simulate(artifact: dict, *, alpha: float = 0.5, mode: str = "ftc", h: float = 1e-3,
             t_end: float = 6.0, passive_c: float | None = None, mu: float = DEFAULT_MU,
             p: QuarterCarParameters = TABLE1, height: float = 0.03, start: float = 1.0,
             duration: float = 0.5, estimator_tuning: dict | None = None) -> dict:
    """Bump scenario; returns time series (numpy arrays). mode: 'ftc' | 'nominal' | 'passive'."""
    plant = QuarterCar(p)
    est = FafeEstimator(artifact["observer"], p, **(estimator_tuning or {}))
    ctrl = LpvController(artifact["controller"], p, mu=mu, rho_min=0.01, rho_max=1.0,
                         fault_tolerant=(mode == "ftc"))
    n = int(round(t_end / h))
    keys = ("t", "zs", "zs_dot", "zus", "zus_dot", "zdef", "zs_ddot", "zus_ddot", "zr", "F_req",
            "F_sa",
            "u", "rho", "eps", "alpha_hat", "f_hat", "F_tire")
    out = {k: np.empty(n + 1) for k in keys}

    def ctrl_out(x, ah):
        zdd = x[1] - x[3]
        if passive_c is not None:
            return passive_c * zdd, 0.0, float("nan"), float("nan")
        return ctrl.outputs(x, zdd, ah)

    x = plant.x
    ah = est.outputs(0.0, 0.0, 0.0)[1]
    F_req, u, rho, eps = ctrl_out(x, ah)
    for k in range(n + 1):
        t = k * h
        zr, zr_dot = bump(t, height, start, duration)
        zdef, zdd = x[0] - x[2], x[1] - x[3]
        f_hat, ah = est.outputs(zdef, zdd, F_req)[:2]
        acc = plant.accelerations(zr, F_req, alpha)
        for key, v in (("t", t), ("zs", x[0]), ("zs_dot", x[1]), ("zus", x[2]),
                       ("zus_dot", x[3]), ("zdef", zdef), ("zs_ddot", acc[0]),
                       ("zus_ddot", acc[1]), ("zr", zr),
                       ("F_req", F_req), ("F_sa", plant.damper_force(zdd, F_req, alpha)),
                       ("u", u), ("rho", rho), ("eps", eps), ("alpha_hat", ah),
                       ("f_hat", f_hat), ("F_tire", p.kt * (x[2] - zr))):
            out[key][k] = v
        if k == n:
            break
        plant.step(h, zr, zr_dot, F_req, alpha)
        x = plant.x
        zdef, zdd = x[0] - x[2], x[1] - x[3]
        est.step(h, zdef, zdd, F_req)
        ah = est.outputs(zdef, zdd, F_req)[1]
        if passive_c is None:
            ctrl.step(h, x, zdd, ah)
        F_req, u, rho, eps = ctrl_out(x, ah)
    return out


def metrics(r: dict, alpha: float | None = None) -> dict:
    """The DESIGN.md metrics of one run (SI units), as for the co-simulation."""
    from analysis.metrics import signal_metrics

    return signal_metrics(r["t"], r["zs"], r["zus"], r["zdef"], r["zs_ddot"], r["F_tire"],
                          r["alpha_hat"], alpha)


def bump_study(artifact: dict, h: float = 1e-3) -> dict:
    """The runs of the bump scenario and their metrics."""
    p = TABLE1
    runs = {
        "nominal": dict(alpha=0.5, mode="nominal"),
        "ftc": dict(alpha=0.5, mode="ftc"),
        "nominal_healthy": dict(alpha=1.0, mode="nominal"),
        "ftc_healthy": dict(alpha=1.0, mode="ftc"),
        "ftc_alpha08": dict(alpha=0.8, mode="ftc"),
        "passive_c0": dict(alpha=0.5, mode="passive", passive_c=p.c0),
        "passive_c0_healthy": dict(alpha=1.0, mode="passive", passive_c=p.c0),
        "passive_cmin": dict(alpha=0.5, mode="passive", passive_c=p.c_min),
    }
    res = {}
    for name, kw in runs.items():
        r = simulate(artifact, h=h, **kw)
        res[name] = metrics(r, kw["alpha"] if kw["mode"] != "passive" else None)
    return res


def finite(r: dict) -> bool:
    return all(math.isfinite(float(np.max(np.abs(v)))) for v in r.values())
