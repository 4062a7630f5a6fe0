"""Numerical cores: rho(eps), convex combination, modes, finiteness, estimator convergence."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.core.fafe import FafeEstimator
from fmus.core.lpv_controller import LpvController, expm, rho_of_eps
from fmus.core.model import TABLE1, project
from synthesis import artifact as art_io
from synthesis.closed_loop import metrics, simulate


@pytest.fixture(scope="module")
def art() -> dict:
    return art_io.read()


def ctrl(art, ftc: bool, mu: float = 50.0) -> LpvController:
    return LpvController(art["controller"], TABLE1, mu=mu, rho_min=0.01, rho_max=1.0,
                         fault_tolerant=ftc)


def test_rho_of_eps_breakpoints():
    assert rho_of_eps(0.0, 1.0, 0.01, 1.0) == 0.01
    assert rho_of_eps(1.0, 1.0, 0.01, 1.0) == pytest.approx(0.01)
    assert rho_of_eps(1.5, 1.0, 0.01, 1.0) == pytest.approx(0.505)
    assert rho_of_eps(2.0, 1.0, 0.01, 1.0) == pytest.approx(1.0)
    assert rho_of_eps(5.0, 1.0, 0.01, 1.0) == 1.0


def test_convex_combination_at_vertices(art):
    c = ctrl(art, False)
    assert np.allclose(c.gain(0.01), art["controller"]["K_rho_min"])
    assert np.allclose(c.gain(1.0), art["controller"]["K_rho_max"])
    mid = 0.5 * (np.array(art["controller"]["K_rho_min"]) + art["controller"]["K_rho_max"])
    assert np.allclose(c.gain(0.505), mid)


@pytest.mark.parametrize("kw, name", [({"mu": -1.0}, "mu"), ({"rho_min": 0.0}, "rho_min"),
                                      ({"rho_max": 2.0}, "rho_max")])
def test_bad_parameters(art, kw, name):
    args = dict(mu=1.0, rho_min=0.01, rho_max=1.0, fault_tolerant=True)
    args.update(kw)
    with pytest.raises(ValueError, match=name):
        LpvController(art["controller"], TABLE1, **args)


def test_bad_estimator_tuning(art):
    with pytest.raises(ValueError, match="gamma"):
        FafeEstimator(art["observer"], TABLE1, gamma=-1.0)
    with pytest.raises(ValueError, match="unknown"):
        FafeEstimator(art["observer"], TABLE1, nope=1.0)


def test_expm_matches_scipy():
    import scipy.linalg as sla

    M = np.random.default_rng(1).standard_normal((6, 6)) * 30
    assert np.allclose(expm(M), sla.expm(M), rtol=1e-9, atol=1e-9 * np.abs(sla.expm(M)).max())


@settings(max_examples=60, deadline=None)
@given(st.floats(-1, 1), st.floats(0, 1), st.floats(-2000, 2000), st.booleans())
def test_freq_finite_and_modes(zdd, ah, uf, ftc):
    a = art_io.read()
    c = ctrl(a, ftc)
    c.set_state({"eta": [0.0, 0.0, 0.0, 0.0, uf / c.fu]})
    F_req, u, rho, eps = c.outputs((0.0, zdd, 0.0, 0.0), zdd, ah)
    assert math.isfinite(F_req) and 0.01 <= rho <= 1.0
    Fd = TABLE1.c0 * zdd + u
    a = ah if ftc else 1.0
    lo, hi = sorted((TABLE1.c_min * zdd * a, TABLE1.c_max * zdd * a))
    assert eps == pytest.approx(max(lo - Fd, Fd - hi, 0.0), abs=1e-9)
    if not ftc:
        assert F_req == Fd
    else:
        assert F_req == pytest.approx(Fd / max(ah, 0.2))
    assert abs(project(F_req, zdd)) <= TABLE1.c_max * abs(zdd) + 1e-9


def test_state_roundtrip_bit_identical(art):
    c, e = ctrl(art, True), FafeEstimator(art["observer"], TABLE1)
    for k in range(20):
        x = (0.01 * k, 0.1, 0.0, -0.1)
        c.step(1e-3, x, 0.2, 0.7)
        e.step(1e-3, 0.01, 0.2, 500.0)
    sc, se = c.get_state(), e.get_state()
    assert se["hold"] > 0.0  # the gate's hold timer is part of the saved state
    assert "s_road" in se and "P_road" in se  # and the smooth-road filter
    json.dumps(se)
    c.step(1e-3, (0.1, 0.1, 0.0, 0.0), 0.1, 0.5)
    e.step(1e-3, 0.02, 0.1, 300.0)
    after = (c.get_state(), e.get_state())
    c.set_state(sc)
    e.set_state(se)
    c.step(1e-3, (0.1, 0.1, 0.0, 0.0), 0.1, 0.5)
    e.step(1e-3, 0.02, 0.1, 300.0)
    assert (c.get_state(), e.get_state()) == after


def test_alpha_hat_defined_at_zero_force(art):
    e = FafeEstimator(art["observer"], TABLE1)
    for _ in range(100):
        e.step(1e-3, 0.0, 0.0, 0.0)
    f_hat, ah = e.outputs(0.0, 0.0, 0.0)[:2]
    assert ah == 1.0 and f_hat == 0.0


@pytest.mark.parametrize("alpha", [0.5, 0.8, 1.0])
def test_estimator_converges_in_bump(art, alpha):
    m = metrics(simulate(art, alpha=alpha, mode="ftc", t_end=4.0), alpha)
    assert m["alpha_hat_settle_time"] is not None and m["alpha_hat_settle_time"] <= 2.5
    assert abs(m["alpha_hat_final"] - alpha) < 0.05


def test_bump_claims(art):
    nom = metrics(simulate(art, alpha=0.5, mode="nominal"))
    ftc = metrics(simulate(art, alpha=0.5, mode="ftc"))
    assert ftc["peak_zs"] < nom["peak_zs"] and ftc["peak_zdef"] < nom["peak_zdef"]
    nh = metrics(simulate(art, alpha=1.0, mode="nominal"))
    pc = metrics(simulate(art, alpha=1.0, mode="passive", passive_c=TABLE1.c0))
    assert nh["rms_zs_ddot"] <= 0.9 * pc["rms_zs_ddot"]


def test_alpha_identified_during_bump(art):
    """The smooth-road prior identifies alpha while the bump is on: a real FTC gain."""
    nom = metrics(simulate(art, alpha=0.5, mode="nominal", t_end=3.0))
    r = simulate(art, alpha=0.5, mode="ftc", t_end=3.0)
    ftc = metrics(r)
    assert np.interp(1.5, r["t"], r["alpha_hat"]) < 0.7
    # at least half of the oracle gain (alpha_hat = 0.5 from t = 0: -4.8 %, -13.6 %)
    assert ftc["peak_zs"] <= 0.976 * nom["peak_zs"]
    assert ftc["peak_zdef"] <= 0.932 * nom["peak_zdef"]
    # with a road rate free to move at any frequency (no smoothness prior) the gain is lost
    r = simulate(art, alpha=0.5, mode="ftc", t_end=1.6, estimator_tuning={"q_jerk": 1e12})
    sel = (r["t"] >= 1.0) & (r["t"] <= 1.5)
    assert r["alpha_hat"][sel].min() < 0.2 or np.interp(1.5, r["t"], r["alpha_hat"]) > 0.7


def test_estimator_state_validation(art):
    e = FafeEstimator(art["observer"], TABLE1)
    st0 = e.get_state()
    assert set(st0) == {"s", "P", "s_det", "P_det", "s_road", "P_road", "hold"}
    with pytest.raises(ValueError, match="hold"):
        e.set_state({**st0, "hold": -1.0})
    with pytest.raises(ValueError, match="P_det"):
        e.set_state({**st0, "P_det": [[0.0] * 7] * 6})
    with pytest.raises(ValueError, match="s_road"):
        e.set_state({**st0, "s_road": [0.0] * 5})
    with pytest.raises(ValueError, match="q_jerk"):
        FafeEstimator(art["observer"], TABLE1, q_jerk=0.0)
    with pytest.raises(ValueError, match="t_hold"):
        FafeEstimator(art["observer"], TABLE1, t_hold=-0.1)


@pytest.mark.parametrize("alpha, lo", [(0.5, 0.3), (1.0, 0.7)])
def test_alpha_hat_does_not_collapse_in_bump(art, alpha, lo):
    r = simulate(art, alpha=alpha, mode="ftc", t_end=1.6)
    sel = (r["t"] >= 1.0) & (r["t"] <= 1.5)
    assert r["alpha_hat"][sel].min() >= lo
    # without the unknown-input gate (threshold never reached) alpha_hat collapses
    r = simulate(art, alpha=alpha, mode="ftc", t_end=1.6, estimator_tuning={"z_gate": 1e12})
    assert r["alpha_hat"][sel].min() < lo


@pytest.mark.parametrize("alpha", [0.5, 1.0])
def test_ftc_converges_with_step(art, alpha):
    ms = [metrics(simulate(art, alpha=alpha, mode="ftc", h=h), alpha) for h in (2e-3, 1e-3, 2e-4)]
    for key in ("peak_zs", "peak_zdef", "alpha_hat_final"):
        ref = ms[-1][key]
        err2, err1 = (abs(m[key] - ref) for m in ms[:2])
        assert err1 <= 0.01 * abs(ref), key
        assert err1 <= err2 + 1e-12, key
