"""FafeEstimator FMU through fmpy: the sensors mode (mode 2), its state estimate, and the state
estimate of the paper mode, against the true states of known trajectories."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description

from fmus.core.model import TABLE1
from fmus.core.quarter_car import QuarterCar
from fmus.core.sensors import CHANNELS, DEFAULT_SIGMA, Sensors
from synthesis.closed_loop import road_function
from tests.fmu_driver import Driver

H = 1e-3
STATE = ("alpha_hat", "zs_hat", "zs_dot_hat", "zus_hat", "zus_dot_hat", "zdef_hat",
         "zdef_dot_hat", "zt_hat", "ms_hat", "learning")
ISO_C_60 = {"profile": 2, "road_class": 3, "seed": 1, "speed": 60}
WARNING = 1  # fmi2Warning


def _trajectory(road: dict, alpha: float, t_end: float, ms: float = TABLE1.ms,
                seed: int = 1, sigma_scale: float = 1.0) -> dict[str, np.ndarray]:
    """A passive car (F_req = c0 zdef_dot) on ``road`` with a damper of efficiency alpha,
    sampled as in the co-simulation: the sample k is taken at t_k+1 after the plant step,
    with the request F_req(t_k) that the estimator is given with it."""
    from dataclasses import replace

    car = QuarterCar(replace(TABLE1, ms=ms))
    at = road_function(road)
    sens = Sensors(tuple(DEFAULT_SIGMA[c] * sigma_scale for c in CHANNELS), (0.0,) * 3,
                   (0.0,) * 3, seed)
    n = round(t_end / H)
    keys = ("zdef_m", "zs_ddot_m", "zus_ddot_m", "F_req", "zs", "zs_dot", "zus", "zus_dot",
            "zr")
    out = {k: np.empty(n) for k in keys}
    for k in range(n):
        zr, zr_dot = at(k * H)
        x = car.x
        F = TABLE1.c0 * (x[1] - x[3])
        car.step(H, zr, zr_dot, F, alpha)
        x = car.x
        acc = car.accelerations(car.road_now(zr, zr_dot), F, alpha)
        sens.step(H)
        y = sens.measure((x[0] - x[2], acc[0], acc[1]))
        for key, v in zip(keys, (*y, F, *x, at((k + 1) * H)[0])):
            out[key][k] = v
    out["t"] = (np.arange(n) + 1) * H
    out["zdef"] = out["zs"] - out["zus"]
    out["zdef_dot"] = out["zs_dot"] - out["zus_dot"]
    return out


def _estimate(fmu_dir, tr: dict, mode: int = 2, **starts) -> dict[str, np.ndarray]:
    rows = []
    with Driver(fmu_dir / "FafeEstimator.fmu", {"mode": mode, **starts}) as d:
        for k in range(len(tr["t"])):
            if mode == 2:
                d.set(zdef_m=tr["zdef_m"][k], zs_ddot_m=tr["zs_ddot_m"][k],
                      zus_ddot_m=tr["zus_ddot_m"][k], F_req=tr["F_req"][k])
            else:
                d.set(zdef=tr["zdef"][k], zdef_dot=tr["zdef_dot"][k], F_req=tr["F_req"][k])
            d.step(H)
            rows.append(d.get(*STATE))
        log = list(d.log)
    est = dict(zip(STATE, np.array(rows).T))
    est["log"] = log
    return est


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def iso_run(fmu_dir):
    tr = _trajectory(ISO_C_60, 0.5, 6.0)
    return tr, _estimate(fmu_dir, tr)


def test_sensors_mode_learns_alpha_and_the_mass_on_a_random_road(iso_run):
    tr, est = iso_run
    m = tr["t"] >= 3.0
    assert abs(np.mean(est["alpha_hat"][m]) - 0.5) < 0.02
    assert abs(est["ms_hat"][-1] - TABLE1.ms) < 0.02 * TABLE1.ms
    assert np.all(est["learning"][m] == 1.0)  # a rough road excites the damper throughout


def test_sensors_mode_state_estimate_against_the_true_states(iso_run):
    """The state estimate of a car on ISO C at 60 km/h, from 2 s on (default noise)."""
    tr, est = iso_run
    m = tr["t"] >= 2.0
    err = {k: est[f"{k}_hat"][m] - tr[k][m] for k in ("zdef", "zdef_dot", "zs_dot",
                                                      "zus_dot", "zs", "zus")}
    zt = tr["zus"][m] - tr["zr"][m]
    assert _rms(err["zdef"]) < 1e-4  # below the height sensor's own noise
    assert _rms(err["zdef_dot"]) < 4e-3 and _rms(err["zdef_dot"]) < 0.02 * _rms(
        tr["zdef_dot"][m])
    assert _rms(est["zt_hat"][m] - zt) < 3e-4 and _rms(est["zt_hat"][m] - zt) < 0.1 * _rms(zt)
    for k in ("zs_dot", "zus_dot"):  # washout integrals: the body-mode band is kept
        assert _rms(err[k]) < 0.15 * _rms(tr[k][m]), k
    for k in ("zs", "zus"):  # absolute displacement is not observable: washout, forgets
        assert _rms(err[k]) < 0.5 * _rms(tr[k][m]), k


def test_paper_mode_state_estimate_on_the_flat_road_after_the_bump(fmu_dir):
    """Paper mode, noise-free zdef and zdef_dot: once the road is flat again (t >= 2.5 s) the
    absolute positions it reports (flat road assumed) are the true ones."""
    tr = _trajectory({}, 0.5, 6.0, sigma_scale=0.0)
    est = _estimate(fmu_dir, tr, mode=1)
    m = tr["t"] >= 2.5
    for k, tol in (("zs", 2e-4), ("zus", 2e-4), ("zdef", 2e-4), ("zs_dot", 2e-3),
                   ("zus_dot", 2e-3), ("zdef_dot", 2e-3)):
        assert np.max(np.abs(est[f"{k}_hat"][m] - tr[k][m])) < tol, k
    assert np.max(np.abs(est["zt_hat"][m] - tr["zus"][m])) < 2e-4
    assert np.all(est["ms_hat"] == TABLE1.ms) and np.all(est["learning"] == 1.0)


def test_at_rest_with_noise_the_estimate_is_frozen(fmu_dir):
    """A car at rest with noisy sensors (the paper mode's alpha_hat climbed from 0.5 to 1 in
    0.5 s there): nothing excites the damper, so alpha_hat stays at its prior."""
    tr = _trajectory({"profile": 1, "bump_height": 0.0}, 0.5, 3.0)
    est = _estimate(fmu_dir, tr, alpha0=0.5)
    assert np.all(est["alpha_hat"] == 0.5)
    assert np.all(est["learning"] == 0.0)


@pytest.mark.parametrize("seed", [3, 4])
def test_alpha_hat_stays_in_the_unit_interval_on_hostile_inputs(fmu_dir, seed):
    """Random sensor samples and requests, far from any car: alpha_hat stays in [0, 1] and
    every output stays finite."""
    rng = np.random.default_rng(seed)
    with Driver(fmu_dir / "FafeEstimator.fmu", {"mode": 2}) as d:
        for _ in range(1500):
            d.set(zdef_m=rng.uniform(-0.1, 0.1), zs_ddot_m=rng.uniform(-100.0, 100.0),
                  zus_ddot_m=rng.uniform(-900.0, 900.0), F_req=rng.uniform(-5e3, 5e3))
            d.step(H)
            out = d.get(*STATE, "f_hat")
            assert 0.0 <= out[0] <= 1.0
            assert np.all(np.isfinite(out))


def test_no_direct_feedthrough_but_f_hat(fmu_dir):
    """Every output but f_hat depends on the state only: no algebraic loop when the
    estimator's inputs come from feed-through outputs (plant.zs_ddot depends on F_req)."""
    md = read_model_description(str(fmu_dir / "FafeEstimator.fmu"))
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert deps.pop("f_hat") == ["F_req", "zdef_dot"]
    assert all(v == [] for v in deps.values()), deps
    assert set(deps) >= set(STATE)


@pytest.mark.parametrize("mode, h, warned", [(2, 2e-3, False), (2, 1e-4, False),
                                             (2, 4e-3, True), (1, 4e-3, True),
                                             (1, 1e-3, False)])
def test_step_outside_the_validated_range_is_a_logged_warning(fmu_dir, mode, h, warned):
    with Driver(fmu_dir / "FafeEstimator.fmu", {"mode": mode}) as d:
        for _ in range(5):
            d.fmu.doStep(d.t, h)
            d.t += h
        msgs = [m for _, status, m in d.log if status == WARNING and "validated" in m]
    assert len(msgs) == (1 if warned else 0), msgs  # logged once, not at every step
    if warned:
        assert f"{h:g} s" in msgs[0]
