"""QuarterCar FMU, driven through fmpy: accuracy, dissipativity, rest, energy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from fmus.core import model, road
from tests.fmu_driver import Driver

H = 1e-3
STATE = ("zs", "zs_dot", "zus", "zus_dot")


def _bump(t):
    return road.bump(t, 0.03, 1.0, 0.5)


def _run_plant(fmu_dir, alpha, t_end=3.0, use_rate=False, F_req=None):
    n = round(t_end / H)
    xs = np.zeros((n + 1, 4))
    with Driver(fmu_dir / "QuarterCar.fmu", {"alpha": alpha}) as d:
        for k in range(n):
            zr, zr_dot = _bump(k * H)
            d.set(zr=zr, zr_dot=zr_dot if use_rate else 0.0,
                  F_req=0.0 if F_req is None else F_req[k])
            d.step(H)
            xs[k + 1] = d.get(*STATE)
    return xs


@pytest.mark.parametrize("alpha", [1.0, 0.5])
def test_zero_order_hold_matches_matrix_exponential(fmu_dir, alpha):
    """F_req = 0 is the linear passive car with damper alpha*c_min; exact ZOH solution."""
    ss = model.state_space(c=alpha * model.TABLE1.c_min)
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4] = ss.A, ss.B1[:, 0]
    Phi = scipy.linalg.expm(M * H)
    xs = _run_plant(fmu_dir, alpha)
    x = np.zeros(4)
    ref = [x]
    for k in range(len(xs) - 1):
        x = Phi[:4, :4] @ x + Phi[:4, 4] * _bump(k * H)[0]
        ref.append(x)
    err = np.max(np.abs(xs[:, 0] - np.array(ref)[:, 0]))
    assert err <= 1e-6, err
    assert np.max(np.abs(xs[:, 0])) > 0.03  # the bump really excited the car


@pytest.mark.parametrize("alpha", [1.0, 0.5])
def test_road_rate_input_matches_continuous_solution(fmu_dir, alpha):
    """With zr_dot connected, the plant follows the continuous bump (solve_ivp 1e-10)."""
    ss = model.state_space(c=alpha * model.TABLE1.c_min)
    sol = solve_ivp(lambda t, x: ss.A @ x + ss.B1[:, 0] * _bump(t)[0], (0.0, 3.0),
                    np.zeros(4), method="DOP853", rtol=1e-10, atol=1e-13,
                    t_eval=np.arange(3001) * H, max_step=1e-3)
    xs = _run_plant(fmu_dir, alpha, use_rate=True)
    err = np.max(np.abs(xs[:, 0] - sol.y[0]))
    assert err <= 1e-6, err


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(alpha=st.floats(0.0, 1.0),
       forces=st.lists(st.floats(-2e4, 2e4), min_size=40, max_size=40),
       road_amp=st.floats(0.005, 0.05))
def test_delivered_force_is_semi_active(fmu_dir, alpha, forces, road_amp):
    """Whatever is requested, F_sa lies in alpha * D(zdef_dot) (Fig. 2-3, eq. 3)."""
    p = model.TABLE1
    with Driver(fmu_dir / "QuarterCar.fmu", {"alpha": alpha}) as d:
        for k in range(200):
            t = k * 2e-3
            zr, zr_dot = road.bump(t, road_amp, 0.0, 0.4)
            F = forces[k % len(forces)]
            d.set(zr=zr, zr_dot=zr_dot, F_req=F)
            v, F_sa = d.get("zdef_dot", "F_sa")
            lo, hi = sorted((alpha * p.c_min * v, alpha * p.c_max * v))
            assert lo - 1e-9 <= F_sa <= hi + 1e-9
            assert F_sa == pytest.approx(alpha * model.project(F, v), abs=1e-9)
            d.step(2e-3)


def test_rest_stays_at_rest_whatever_is_requested(fmu_dir):
    rng = np.random.default_rng(7)
    with Driver(fmu_dir / "QuarterCar.fmu", {"alpha": 0.7}) as d:
        for _ in range(500):
            d.set(F_req=float(rng.uniform(-1e4, 1e4)))
            d.step(H)
            assert d.get(*STATE, "F_sa", "zs_ddot") == [0.0] * 6


def test_energy_never_increases_on_flat_road(fmu_dir):
    """After the bump (zr = 0) no request can add energy: the damper only dissipates."""
    rng = np.random.default_rng(3)
    n = 3000
    F_req = rng.uniform(-5e3, 5e3, size=n)
    xs = _run_plant(fmu_dir, 0.8, t_end=n * H, F_req=F_req)
    after = xs[round(1.5 / H):]
    E = np.array([model.mechanical_energy(x) for x in after])
    assert E[0] > 1.0
    assert np.all(np.diff(E) <= 1e-9 * E[:-1]), np.max(np.diff(E) / E[:-1])
