"""Monolithic closed-loop simulation (no FMUs): road + plant + estimator + controller cores.

Same sampled-data structure as a Gauss-Seidel co-simulation at step h of the scenario
systems (master/scenarios/systems.py), two configurations:

* ``paper`` (order plant -> estimator -> controller -> road, fault): over [t_k, t_k+1] the
  plant is stepped with the held F_req(t_k); the estimator (paper mode) is then stepped with
  the plant's new outputs y(t_k+1) = (zdef, zdef_dot) and the held F_req(t_k); the
  controller samples the plant's true state at t_k+1, the road height of t_k (the road
  steps last) and alpha_hat(t_k+1); its request F_req(t_k+1) is held over the next step.
* ``realistic`` (order plant -> sensors -> estimator -> controller -> road, fault): after
  the plant step the Sensors core draws the noise sample of t_k+1 and measures the plant's
  zdef, zs_ddot, zus_ddot at t_k+1 (accelerations with the inputs the plant still holds:
  F_req(t_k), alpha(t_k), zr(t_k)); the estimator (sensors mode) steps with those samples
  and F_req(t_k); the controller samples the same three measurements (through its own
  observer) and the estimator's alpha_hat only.

Passive runs request F_req = c zdef_dot (a passive damper senses nothing: the true rate).
Road, fault and sensors are given as the start values of the RoadProfile, FaultProfile and
Sensors FMUs (the same dicts configure the co-simulation systems). The sensors' sigma_* and
q_* are the declared sensor specification, which the estimator and the controller's
observer assume too (as the scenario systems set it on all three); ``noise_factor`` makes
the parts noisier than declared.
"""

from __future__ import annotations

import math

import numpy as np

from fmus.core import fault as fault_profiles
from fmus.core.controller_ecu import ControllerEcu
from fmus.core.design import Design
from fmus.core.fafe import FafeEstimator
from fmus.core.fafe_sensors import SensorFafeEstimator
from fmus.core.lpv_controller import DEFAULT_MU, LpvController
from fmus.core.model import TABLE1, QuarterCarParameters
from fmus.core.quarter_car import QuarterCar
from fmus.core.road import (
    PAPER_BUMP_LENGTH,
    PAPER_SPEED,
    Iso8608Road,
    bump,
    bump_duration,
    bump_problems,
    bump_train,
)
from fmus.core.sensors import CHANNELS, SPEC, Sensors, SensorSpec
from fmus.core.suspension_observer import SuspensionObserver

CONFIGS = ("paper", "realistic")
MODES = ("ftc", "nominal", "oracle", "passive")
ESTIMATOR_MODES = {"paper": 1, "sensors": 2}  # FafeEstimator parameter ``mode``

# RoadProfile / FaultProfile / Sensors FMU defaults (fmus/slaves/*.py)
_ROAD_DEFAULTS = {"profile": 1, "road_class": 4, "seed": 1, "bump_height": 0.03,
                  "bump_start": 1.0, "bump_length": PAPER_BUMP_LENGTH, "bump_count": 1,
                  "bump_spacing": 10.0, "speed": PAPER_SPEED}
_FAULT_DEFAULTS = {"shape": fault_profiles.CONSTANT, "alpha0": 1.0, "alpha1": 0.5, "t0": 0.0,
                   "t1": 1.0, "period": 120.0}


def road_function(road: dict):
    """zr(t), zr_dot(t) of a RoadProfile configuration (its FMU start values)."""
    unknown = sorted(set(road) - set(_ROAD_DEFAULTS))
    if unknown:
        raise ValueError(f"unknown road parameter(s) {unknown}; allowed: {list(_ROAD_DEFAULTS)}")
    r = {**_ROAD_DEFAULTS, **road}
    if int(r["profile"]) == 2:
        return Iso8608Road("ABCDEFGH"[int(r["road_class"]) - 1], float(r["speed"]),
                           int(r["seed"]))
    height, start, count = float(r["bump_height"]), float(r["bump_start"]), int(r["bump_count"])
    problems = bump_problems(height, start, float(r["bump_length"]), float(r["speed"]), count,
                             float(r["bump_spacing"]))
    if problems:
        raise ValueError("; ".join(problems))
    duration = bump_duration(float(r["bump_length"]), float(r["speed"]))
    period = bump_duration(float(r["bump_spacing"]), float(r["speed"]))
    return lambda t: bump_train(t, height, start, duration, count, period)


def fault_function(fault: dict):
    """alpha(t) of a FaultProfile configuration (its FMU start values)."""
    unknown = sorted(set(fault) - set(_FAULT_DEFAULTS))
    if unknown:
        raise ValueError(f"unknown fault parameter(s) {unknown}; allowed: "
                         f"{list(_FAULT_DEFAULTS)}")
    f = {**_FAULT_DEFAULTS, **fault}
    args = (int(f["shape"]), float(f["alpha0"]), float(f["alpha1"]), float(f["t0"]),
            float(f["t1"]), float(f["period"]))
    problems = fault_profiles.profile_problems(*args)
    if problems:
        raise ValueError("; ".join(problems))
    return lambda t: fault_profiles.alpha_at(t, *args)


def declared_spec(sensors: dict | None) -> SensorSpec:
    """The sensor specification of a Sensors FMU configuration (its sigma_*, q_*)."""
    s = dict(sensors or {})
    allowed = ([f"{k}_{c}" for k in ("sigma", "bias", "q") for c in CHANNELS]
               + ["seed", "noise_factor"])
    unknown = sorted(set(s) - set(allowed))
    if unknown:
        raise ValueError(f"unknown sensor parameter(s) {unknown}; allowed: {allowed}")
    return SensorSpec(**{k: float(s[k]) for k in SPEC if k in s})


def sensors_core(sensors: dict | None) -> Sensors:
    """The Sensors core of a Sensors FMU configuration (sigma_*, bias_*, q_*, seed,
    noise_factor: the parts' noise over the declared sigma_*)."""
    s = dict(sensors or {})
    spec, factor = declared_spec(s), float(s.get("noise_factor", 1.0))
    return Sensors(sigma=tuple(factor * getattr(spec, f"sigma_{c}") for c in CHANNELS),
                   bias=tuple(float(s.get(f"bias_{c}", 0.0)) for c in CHANNELS),
                   quantum=tuple(getattr(spec, f"q_{c}") for c in CHANNELS),
                   seed=int(s.get("seed", 1)))


def simulate(artifact: Design, *, alpha: float = 0.5, mode: str = "ftc", h: float = 1e-3,
             t_end: float = 6.0, passive_c: float | None = None, mu: float = DEFAULT_MU,
             p: QuarterCarParameters = TABLE1, height: float = 0.03, start: float = 1.0,
             duration: float = 0.5, estimator_tuning: dict | None = None,
             config: str = "paper", road: dict | None = None, fault: dict | None = None,
             sensors: dict | None = None, plant_p: QuarterCarParameters | None = None,
             law: dict | None = None) -> dict:
    """One closed-loop run; returns time series (numpy arrays).

    mode: 'ftc' | 'nominal' | 'oracle' (the FTC controller fed the true alpha of the
    fault profile, as the sweep's oracle-ftc mode wires it: fault.alpha read before the
    fault steps, i.e. alpha(t_k) at the sample of t_k+1) | 'passive' (with ``passive_c``).
    ``config``: 'paper' (paper
    estimator on the noise-free zdef, zdef_dot; controller on the true state) or
    'realistic' (Sensors core; sensors-mode estimator; controller on its outputs only).
    Road: the paper's bump (``height``, ``start``, ``duration``) unless ``road`` gives
    RoadProfile start values; fault: constant ``alpha`` unless ``fault`` gives FaultProfile
    start values; ``sensors``: Sensors start values (realistic). ``p``: the parameters the
    estimator and controller are designed with; ``plant_p``: the plant's (default ``p``;
    e.g. a loaded car); ``law``: further LpvController keywords (e.g. ``v_guard``)."""
    if config not in CONFIGS:
        raise ValueError(f"config = {config!r} is not allowed: choose one of {CONFIGS}")
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r} is not allowed: choose one of {MODES}")
    oracle = mode == "oracle"
    road_at = road_function(road) if road is not None else (
        lambda t: bump(t, height, start, duration))
    alpha_at = fault_function(fault) if fault is not None else (lambda t: alpha)
    plant = QuarterCar(p if plant_p is None else plant_p)
    c = artifact.controller
    law = LpvController(c, p, mu=mu, rho_min=c.rho_min, rho_max=c.rho_max,
                        fault_tolerant=mode in ("ftc", "oracle"), **(law or {}))
    n = int(round(t_end / h))
    if config == "realistic":
        spec = declared_spec(sensors)
        observer = SuspensionObserver(p, spec)
        return _realistic(artifact, plant, ControllerEcu(law, p, "sensors", observer),
                          road_at, alpha_at, n, h, passive_c, p,
                          {**spec.__dict__, **(estimator_tuning or {})}, sensors, oracle)
    ecu = ControllerEcu(law, p, "state")
    est = FafeEstimator(artifact.observer, p, **(estimator_tuning or {}))
    kt = plant.p.kt
    keys = ("t", "zs", "zs_dot", "zus", "zus_dot", "zdef", "zs_ddot", "zus_ddot", "zr", "F_req",
            "F_sa", "u", "rho", "eps", "alpha_hat", "f_hat", "F_tire", "alpha")
    rows: list[tuple] = []  # one tuple a sample, the columns at the end

    x = plant.x
    F_req, u, rho, eps = _controller_outputs(ecu, passive_c, x)
    for k in range(n + 1):
        t = k * h
        zr, zr_dot = road_at(t)
        a_true = alpha_at(t)
        zdef, zdd = x[0] - x[2], x[1] - x[3]
        f_hat, ah = est.outputs(zdef, zdd, F_req)[:2]
        acc = plant.accelerations(zr, F_req, a_true)
        rows.append((t, x[0], x[1], x[2], x[3], zdef, acc[0], acc[1], zr, F_req,
                     plant.damper_force(zdd, F_req, a_true), u, rho, eps, ah, f_hat,
                     kt * (x[2] - zr), a_true))  # the order of keys
        if k == n:
            break
        plant.step(h, zr, zr_dot, F_req, a_true)
        x = plant.x
        zdef, zdd = x[0] - x[2], x[1] - x[3]
        est.step(h, zdef, zdd, F_req)
        ah = a_true if oracle else est.outputs(zdef, zdd, F_req)[1]
        if passive_c is None:
            ecu.sample_state(h, x[0], x[1], x[2], x[3], zr, ah)
        F_req, u, rho, eps = _controller_outputs(ecu, passive_c, x)
    return _columns(keys, rows)


def _columns(keys: tuple[str, ...], rows: list[tuple]) -> dict:
    """The recorded samples as one float array per key."""
    table = np.array(rows, dtype=float)
    return {k: np.ascontiguousarray(table[:, i]) for i, k in enumerate(keys)}


REALISTIC_KEYS = ("t", "zs", "zs_dot", "zus", "zus_dot", "zdef", "zdef_dot", "zs_ddot",
                  "zus_ddot", "zr", "F_req", "F_sa", "u", "rho", "eps", "alpha_hat", "f_hat",
                  "F_tire", "alpha", "zs_hat", "zs_dot_hat", "zus_hat", "zus_dot_hat",
                  "zdef_hat", "zdef_dot_hat", "zt_hat", "ms_hat", "learning",
                  "sensors_match", "noise_ratio", "zdef_ctrl", "zs_dot_ctrl", "zt_ctrl",
                  "zus_dot_ctrl")


def step_and_measure(plant: QuarterCar, sens: Sensors, h: float, zr: float, zr_dot: float,
                     F_req: float, alpha: float) -> tuple[float, float, float]:
    """Step the plant over h, then measure it as the Sensors FMU does after the plant's
    doStep: at t + h with the inputs the plant still holds (the road extrapolated over the
    step, QuarterCar.road_now). Returns (zdef_m, zs_ddot_m, zus_ddot_m)."""
    plant.step(h, zr, zr_dot, F_req, alpha)
    x = plant.x
    acc = plant.accelerations(plant.road_now(zr, zr_dot), F_req, alpha)
    sens.step(h)
    return sens.measure((x[0] - x[2], acc[0], acc[1]))


def _controller_outputs(ecu: ControllerEcu, passive_c: float | None, x):
    """(F_req, u, rho, eps): a passive damper c (x[1] - x[3]) with ``passive_c``, else the
    request the controller holds."""
    if passive_c is not None:
        return passive_c * (x[1] - x[3]), 0.0, float("nan"), float("nan")
    return ecu.law.outputs()


def _realistic(artifact: Design, plant, ecu, road_at, alpha_at, n, h, passive_c, p, tuning,
               sensors, oracle) -> dict:
    """The realistic configuration: plant -> sensors -> estimator -> controller."""
    sens = sensors_core(sensors)
    est = SensorFafeEstimator(artifact.observer.sensors, p, **tuning)
    kt = plant.p.kt
    rows: list[tuple] = []  # one tuple a sample (REALISTIC_KEYS), the columns at the end

    x = plant.x
    F_req, u, rho, eps = _controller_outputs(ecu, passive_c, x)
    for k in range(n + 1):
        t = k * h
        zr, zr_dot = road_at(t)
        a_true = alpha_at(t)
        o = est.outputs(F_req)
        zdd = x[1] - x[3]
        acc = plant.accelerations(zr, F_req, a_true)
        rows.append((t, x[0], x[1], x[2], x[3], x[0] - x[2], zdd, acc[0], acc[1], zr, F_req,
                     plant.damper_force(zdd, F_req, a_true), u, rho, eps, o[1], o[0],
                     kt * (x[2] - zr), a_true, *o[2:], *ecu.x_hat))
        if k == n:
            break
        y = step_and_measure(plant, sens, h, zr, zr_dot, F_req, a_true)
        x = plant.x
        est.step(h, y[0], y[1], y[2], F_req)
        if passive_c is None:
            ecu.sample_sensors(h, y[0], y[1], y[2],
                               a_true if oracle else est.outputs(F_req)[1])
        F_req, u, rho, eps = _controller_outputs(ecu, passive_c, x)
    return _columns(REALISTIC_KEYS, rows)


def metrics(r: dict, alpha: float | None = None) -> dict:
    """The run metrics of one run (:func:`fmus.metrics.signal_metrics`, SI units), as
    for the co-simulation."""
    from fmus.metrics import signal_metrics

    return signal_metrics(r["t"], r["zs"], r["zus"], r["zdef"], r["zs_ddot"], r["F_tire"],
                          r["alpha_hat"], alpha)


def bump_study(artifact: Design, h: float = 1e-3) -> dict:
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
