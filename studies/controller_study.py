"""In-process closed loop for the controller studies: the product cores, rows, J.

Same sampled-data structure as the Gauss-Seidel co-simulation of the scenario systems
(plant, sensors, estimator, controller, road, fault): over [t_k, t_k+1] the plant steps with
the held F_req(t_k); the sensors (realistic) read the plant at t_k+1 with the inputs it still
holds (the road extrapolated over the step, as QuarterCar.road_now); the controller samples
at t_k+1 and holds its new request over the next step. The controller gets either the true
state (paper) or the sensors through its own observer (realistic); alpha_hat is the true
alpha (oracle) or a given function of time.
"""
from __future__ import annotations

import math

import numpy as np

from fmus.core.controller_ecu import ControllerEcu
from fmus.core.design import ControllerDesign
from fmus.core.lpv_controller import DEFAULT_MU, LpvController
from fmus.core.model import TABLE1
from fmus.core.quarter_car import QuarterCar
from fmus.core.road import PAPER_BUMP_LENGTH, Iso8608Road, bump, bump_duration
from fmus.core.sensors import DEFAULT_SIGMA, Sensors
from fmus.core.suspension_observer import SuspensionObserver
from fmus.metrics import performance_index

P = TABLE1
SIGMA = (DEFAULT_SIGMA["zdef"], DEFAULT_SIGMA["zs_ddot"], DEFAULT_SIGMA["zus_ddot"])


def road_of(row: dict):
    if row["road"] == "bump":
        T = bump_duration(PAPER_BUMP_LENGTH, row["speed"])
        hgt = row["height"]
        return (lambda t: bump(t, hgt, 1.0, T)), row.get("stop", 6.0)
    r = Iso8608Road(row["cls"], row["speed"], row["seed"])
    return r, row.get("stop", 20.0)


def alpha_of(row: dict):
    a = row.get("alpha", 1.0)
    if a == "step":
        return lambda t: 1.0 if t < 10.0 else 0.5
    return lambda t: float(a)


def simulate(row: dict, mode, design: ControllerDesign | None = None, *, config: str = "paper",
             h: float = 1e-3, mu: float = DEFAULT_MU, schedule=None, alpha_hat=None,
             record: bool = False, sensor_seed: int = 11, alpha_floor: float = 0.2) -> dict:
    """mode: ('passive', c) | ('lpv', 'nominal' | 'ftc'); alpha_hat None: the true alpha."""
    road, T = road_of(row)
    alpha = alpha_of(row)
    plant = QuarterCar(P)
    n = int(round(T / h))
    keys = ("zs", "zus", "zdef", "zs_ddot", "F_tire", "F_req", "kappa", "rho", "zr")
    out = {k: np.zeros(n + 1) for k in keys}
    ctrl = None
    if mode[0] == "lpv":
        ctrl = LpvController(design, P, mu=mu, rho_min=design.rho_min,
                             rho_max=design.rho_max, fault_tolerant=(mode[1] == "ftc"),
                             schedule=schedule, alpha_floor=alpha_floor)
        ecu = ControllerEcu(ctrl, P, "sensors" if config == "realistic" else "state",
                            SuspensionObserver(P) if config == "realistic" else None)
    if config == "realistic":
        sens = Sensors(SIGMA, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), sensor_seed + row.get("seed", 0))
    F = 0.0
    for k in range(n + 1):
        t = k * h
        zr, zrd = road(t)
        a = alpha(t)
        x = plant.x
        acc = plant.accelerations(zr, F, a)
        for key, v in (("zs", x[0]), ("zus", x[2]), ("zdef", x[0] - x[2]), ("zs_ddot", acc[0]),
                       ("F_tire", P.kt * (x[2] - zr)), ("F_req", F), ("zr", zr)):
            out[key][k] = v
        if ctrl is not None:
            out["kappa"][k], out["rho"][k] = ctrl.kappa, ctrl.rho
        if k == n:
            break
        plant.step(h, zr, zrd, F, a)
        x = plant.x
        if ctrl is None:
            F = mode[1] * (x[1] - x[3])  # a passive damper: its own true rate
            continue
        ah = alpha(t + h) if alpha_hat is None else alpha_hat(t + h)
        if config == "realistic":
            acc = plant.accelerations(zr + zrd * h, F, a)  # the plant's road at t + h
            sens.step(h)
            ecu.sample_sensors(h, *sens.measure((x[0] - x[2], acc[0], acc[1])), ah)
        else:
            ecu.sample_state(h, x[0], x[1], x[2], x[3], zr, ah)  # road of t: steps last
        F = ctrl.F_req
    m = {"rms_zs_ddot": float(np.sqrt(np.mean(out["zs_ddot"] ** 2))),
         "peak_zdef": float(np.max(np.abs(out["zdef"]))),
         "rms_F_tire": float(np.sqrt(np.mean(out["F_tire"] ** 2))),
         "peak_zs": float(np.max(np.abs(out["zs"]))),
         "kappa_mean": float(np.mean(out["kappa"]))}
    if record:
        m["series"] = out
    return m


_REF: dict = {}


def reference(row: dict) -> dict:
    """The healthy passive c0 car on the same road (J's denominators)."""
    key = tuple(sorted((k, v) for k, v in row.items() if k != "alpha"))
    if key not in _REF:
        _REF[key] = simulate({**row, "alpha": 1.0}, ("passive", P.c0))
    return _REF[key]


def J(m: dict, row: dict) -> float:
    return performance_index(m, reference(row))["J"]


def parts(m: dict, row: dict) -> tuple[float, float, float]:
    r = performance_index(m, reference(row))
    return r["zs_ddot"], r["zdef"], r["F_tire"]


def fmt(m: dict, row: dict) -> str:
    a, b, c = parts(m, row)
    return f"{J(m, row):.3f}({a:.2f},{b:.2f},{c:.2f})"


BUMPS = [dict(road="bump", height=hgt, speed=v) for hgt in (0.03, 0.06)
         for v in (20, 30, 50, 70, 90)]
ISO = [dict(road="iso", cls=c, speed=v, seed=s) for c in "ABCD" for v in (30, 60, 90)
       for s in (1, 2)]
ALPHAS = (1.0, 0.7, 0.5, 0.3, "step")

__all__ = ["ALPHAS", "BUMPS", "ISO", "J", "P", "fmt", "parts", "reference", "simulate",
           "math"]


def design_for(weights=None, **changes) -> ControllerDesign:
    """The controller design for the given weights (synthesis.pipeline's LMI and layout)."""
    from dataclasses import replace

    from synthesis import pipeline
    from synthesis.weights import DEFAULT_WEIGHTS

    w = replace(weights or DEFAULT_WEIGHTS, **changes)
    lmi = pipeline.design_lmi(P, w, caps=())
    return pipeline.controller_design(P, w, lmi.K0, lmi.K1, lmi.gamma)
