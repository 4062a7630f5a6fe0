"""Errors in variables of the body-balance regression, measured offline.

The realistic loop (LPV-FTC on the estimates, default sensor noise) runs with the learning
switched off (alpha_hat stays 1, so the requests do not depend on the estimate), and the
damper efficiency is then fitted offline over 1-4.5 s, sprung mass known, by least squares
on ms zs_ddot_m + ks zdef_m = -alpha Fc with five regressors:

* true: Fc at the true zdef_dot (the noise floor: only the accelerometer noise is left);
* plug-in: proj_D(F_req, v_hat), v_hat the deflection-rate filter's estimate;
* posterior mean: E[Fc(v)], v ~ N(v_hat, var_v);
* low-passed: both sides through the estimator's low-pass (f_regression);
* low-passed + compensated: as the estimator does, minus the in-band regressor-error
  variance L[E[(dFc/dv)^2]] rho_v var_v in the normal equation.

    .venv/bin/python studies/estimator_eiv.py
"""

from __future__ import annotations

import numpy as np

from fmus.core.controller_ecu import ControllerEcu
from fmus.core.damper_efficiency import force_posterior
from fmus.core.deflection_rate import filtered_rate_error
from fmus.core.fafe_sensors import SensorFafeEstimator
from fmus.core.lowpass import LowPass
from fmus.core.lpv_controller import DEFAULT_MU, LpvController
from fmus.core.model import TABLE1, project
from fmus.core.quarter_car import QuarterCar
from synthesis.artifact import load
from synthesis.closed_loop import (
    road_function,
    sensors_core,
    step_and_measure,
)

H = 1e-3
ROADS = {"1 cm bump, 10 km/h": {"profile": 1, "bump_height": 0.01, "speed": 10.0},
         "3 cm bump, 30 km/h": {"profile": 1}}


def collect(road: dict, alpha: float, seed: int, t_end: float = 4.5) -> dict:
    art = load()
    p = TABLE1
    plant = QuarterCar(p)
    c = art.controller
    # LPV-FTC on the sensors through its own observer, as in the realistic configuration
    ecu = ControllerEcu(LpvController(c, p, mu=DEFAULT_MU, rho_min=c.rho_min,
                                      rho_max=c.rho_max, fault_tolerant=True), p, "sensors")
    sens = sensors_core({"seed": seed})
    # learning off: a gate no suspension reaches
    est = SensorFafeEstimator(art.observer.sensors, p, snr_zdef=1e12)
    at = road_function(road)
    f_c = est.tuning["f_regression"]
    var, var_f = filtered_rate_error(est.rate, H, LowPass(f_c, 1).coefficients(H))
    rho = var_f / var
    x = plant.x
    F = ecu.law.outputs()[0]
    keys = ("y", "z", "true", "plug", "post", "slope2", "var_v")
    out = {k: [] for k in keys}
    for k in range(round(t_end / H)):
        zr, zr_dot = at(k * H)
        y = step_and_measure(plant, sens, H, zr, zr_dot, F, alpha)
        x = plant.x
        est.step(H, y[0], y[1], y[2], F)
        v_hat, var_v = est.rate.rate, est.rate.var_rate
        post, slope2 = force_posterior(F, v_hat, var_v, p)
        for key, val in zip(keys, (-(p.ms * y[1] + p.ks * y[0]), y[0],
                                   project(F, x[1] - x[3], p), project(F, v_hat, p), post,
                                   slope2, var_v)):
            out[key].append(val)
        ecu.sample_sensors(H, y[0], y[1], y[2], est.outputs(F)[1])
        F = ecu.law.outputs()[0]
    res = {k: np.array(v) for k, v in out.items()}
    res["rho"], res["f_c"] = rho, f_c
    return res


def fits(d: dict) -> dict[str, float]:
    t = (np.arange(len(d["y"])) + 1) * H
    m = (t > 1.0) & (t <= 4.5)

    def ls(x, y, comp=0.0):
        return float(np.sum(x[m] * y[m]) / (np.sum(x[m] ** 2) - np.sum(comp[m] if
                                                                           np.ndim(comp)
                                                                           else 0.0)))

    lp = LowPass(d["f_c"], 3)
    f = np.array([lp.step(H, [a, b, c]) for a, b, c in zip(d["y"], d["post"], d["slope2"])])
    yf, xf, g2f = f.T
    return {"true": ls(d["true"], d["y"]), "plug-in": ls(d["plug"], d["y"]),
            "posterior mean": ls(d["post"], d["y"]), "low-passed": ls(xf, yf),
            "low-passed + compensated": ls(xf, yf, g2f * d["rho"] * d["var_v"])}


def main() -> int:
    print("| road | alpha | seed | " + " | ".join(
        ("true Fc", "plug-in", "posterior mean", "low-passed", "low-passed + compensated"))
        + " |")
    print("|---|---|---|---|---|---|---|---|")
    for name, road in ROADS.items():
        for alpha in (0.5, 1.0):
            for seed in (1, 2, 3):
                r = fits(collect(road, alpha, seed))
                print(f"| {name} | {alpha} | {seed} | "
                      + " | ".join(f"{v:.3f}" for v in r.values()) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
