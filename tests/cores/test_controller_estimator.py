"""Numerical cores: rho(eps), convex combination, the FTC law, anti-windup, the observer,
finiteness, estimator convergence."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.core.design import Design
from fmus.core.fafe import FafeEstimator
from fmus.core.lpv_controller import (
    CompensationSchedule,
    ExcitationSchedule,
    LpvController,
    domain_bounds,
    expm,
    rho_of_eps,
)
from fmus.core.model import TABLE1
from synthesis import artifact as art_io
from synthesis.closed_loop import metrics, simulate


@pytest.fixture(scope="module")
def art() -> Design:
    return art_io.load()


def ctrl(art, ftc: bool, mu: float = 50.0, schedule=None, **kw) -> LpvController:
    c = art.controller
    return LpvController(c, TABLE1, mu=mu, rho_min=c.rho_min, rho_max=c.rho_max,
                         fault_tolerant=ftc, schedule=schedule, **kw)


def test_rho_of_eps_breakpoints():
    assert rho_of_eps(0.0, 1.0, 0.01, 1.0) == 0.01
    assert rho_of_eps(1.0, 1.0, 0.01, 1.0) == pytest.approx(0.01)
    assert rho_of_eps(1.5, 1.0, 0.01, 1.0) == pytest.approx(0.505)
    assert rho_of_eps(2.0, 1.0, 0.01, 1.0) == pytest.approx(1.0)
    assert rho_of_eps(5.0, 1.0, 0.01, 1.0) == 1.0


def test_convex_combination_at_vertices(art):
    c, d = ctrl(art, False), art.controller
    assert np.allclose(c.gain(d.rho_min), d.K_rho_min)
    assert np.allclose(c.gain(d.rho_max), d.K_rho_max)
    mid = 0.5 * (d.K_rho_min + d.K_rho_max)
    assert np.allclose(c.gain(0.5 * (d.rho_min + d.rho_max)), mid)


@pytest.mark.parametrize("kw, name", [({"mu": -1.0}, "mu"), ({"rho_min": 0.0}, "rho_min"),
                                      ({"rho_max": 2.0}, "rho_max"),
                                      ({"alpha_floor": 0.0}, "alpha_floor")])
def test_bad_parameters(art, kw, name):
    c = art.controller
    args = dict(mu=1.0, rho_min=c.rho_min, rho_max=c.rho_max, fault_tolerant=True)
    args.update(kw)
    with pytest.raises(ValueError, match=name):
        LpvController(art.controller, TABLE1, **args)


def test_bad_estimator_tuning(art):
    with pytest.raises(ValueError, match="gamma"):
        FafeEstimator(art.observer, TABLE1, gamma=-1.0)
    with pytest.raises(ValueError, match="unknown"):
        FafeEstimator(art.observer, TABLE1, nope=1.0)


def test_expm_matches_scipy():
    import scipy.linalg as sla

    M = np.random.default_rng(1).standard_normal((6, 6)) * 30
    assert np.allclose(expm(M), sla.expm(M), rtol=1e-9, atol=1e-9 * np.abs(sla.expm(M)).max())


def _sample(c: LpvController, x, zs_ddot: float, alpha_hat: float, h: float = 1e-3):
    """One sample; returns the request before the anti-windup clamp (Fd) as the core saw it."""
    Phi, Gam = c._discrete(h, c.rho)
    eta = Phi @ c.eta + Gam @ np.array(list(x) + [zs_ddot])
    Fd = c.c_b * (x[1] - x[3]) + c.fu * eta[-1]
    c.step(h, x, zs_ddot, alpha_hat)
    return Fd


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.05, 0.05), st.floats(-1, 1), st.floats(-0.01, 0.01),
                          st.floats(-1, 1), st.floats(-20, 20)), min_size=1, max_size=20),
       st.floats(0, 1), st.booleans(), st.booleans())
def test_sample_eps_rho_clamp_and_request(samples, ah, ftc, full):
    """eq. (13)-(14) on the domain g D, the anti-windup clamp on g^lam D, F_req = Fd / g:
    the delivered force alpha_hat proj_D(F_req) of a leaking damper is the clamped request
    (the travel guard off: test_travel_guard)."""
    a = art_io.load()
    c = ctrl(a, ftc, schedule=CompensationSchedule() if full else None, c_guard=0.0)
    for x in samples:
        Fd = _sample(c, x[:4], x[4], ah)
        v = x[1] - x[3]
        g = c.compensation(ah)
        lo, hi = domain_bounds(v, TABLE1, g)
        assert c.eps == pytest.approx(max(lo - Fd, Fd - hi, 0.0), abs=1e-9)
        assert c.rho == rho_of_eps(c.eps, c.mu, c.rho_min, c.rho_max)
        lam = 1.0 if (full or not ftc) else None
        if lam == 1.0:  # the filter state holds a force the (fault-adapted) damper delivers
            assert lo - 1e-9 <= c.F_req * g <= hi + 1e-9
        if not ftc:
            assert g == 1.0 and c.kappa == 0.0
        assert math.isfinite(c.F_req) and c.F_req * g == pytest.approx(c.c_b * v + c.u)


@pytest.mark.parametrize("ft", [True, False])
def test_travel_guard(art, ft):
    """In rebound faster than v_guard (v = zdef_dot > v_guard) the request is never softer
    than c_guard v; in compression, below v_guard and with c_guard = 0 the law is untouched;
    nominal and FTC alike."""
    guarded, free = ctrl(art, ft), ctrl(art, ft, c_guard=0.0)
    assert guarded.v_guard == 0.6 and guarded.c_guard == TABLE1.c0
    rng = np.random.default_rng(3)
    engaged = compressed = 0
    for _ in range(2000):
        x = (0.0, *rng.normal(0.0, (0.6, 0.0, 0.2)))
        zs_ddot, alpha_hat = rng.normal(0.0, 3.0), rng.uniform(0.3, 1.0)
        for law in (guarded, free):
            law.step(1e-3, x, zs_ddot, alpha_hat)
        v = x[1] - x[3]
        if v > 0.6:
            assert guarded.F_req / v >= TABLE1.c0 * (1 - 1e-12)
            assert guarded.F_req == pytest.approx(max(free.F_req / v, TABLE1.c0) * v)
            engaged += free.F_req / v < TABLE1.c0
        else:
            assert guarded.F_req == free.F_req
            compressed += v < -0.6
        guarded.set_state(free.get_state())  # the same law state at every sample
    assert engaged > 50 and compressed > 50  # both directions fast, the guard in one
    with pytest.raises(ValueError, match="c_guard"):
        ctrl(art, ft, c_guard=TABLE1.c_max + 1.0)
    with pytest.raises(ValueError, match="v_guard"):
        ctrl(art, ft, v_guard=-1.0)


def test_excitation_schedule_features():
    """Continuous excitation: kappa -> 1 and the clamp follows the healthy intent (lam -> 0);
    a quiet road arms nothing, and an isolated high-frequency event after it is not
    compensated (kappa stays near 0, faulty-domain clamp); a long swell below the body mode
    is compensated; a sharp feature on a continuous road does not release the compensation
    (kappa comes down only once the excitation is back at its running level)."""
    s, h = ExcitationSchedule(), 1e-3
    t = np.arange(0.0, 8.0, h)
    rng = np.random.default_rng(0)
    v = np.convolve(rng.standard_normal(len(t)), np.ones(20) / 20, mode="same")  # broadband
    out = [s.update(h, (0.0, vi, 0.0, 0.0), 0.0) for vi in v]
    k, lam = np.array(out).T
    assert np.mean(k[-3000:]) > 0.9 and np.mean(lam[-3000:]) < 0.2
    feature = [s.update(h, (0.0, 3.0 * np.sin(2 * np.pi * 8.0 * ti), 0.0, 0.0), 0.0)
               for ti in t[:150]]  # a sharp feature, 8 Hz, 15 times the road's RMS
    assert min(f[0] for f in feature) == pytest.approx(k[-1])  # held through it
    s.reset()
    quiet = [s.update(h, (0.0, 1e-4 * np.sin(6.0 * ti), 0.0, 0.0), 1e-8)
             for ti in t[:5000]]  # a quiet road within the rate estimate's noise
    assert quiet[-1][0] == 0.0  # nothing armed
    burst = [s.update(h, (0.0, 0.3 * np.sin(2 * np.pi * 6.0 * ti), 0.0, 0.0), 1e-8)
             for ti in t[:170]]  # a 90 km/h bump: 6 Hz for 0.17 s
    assert max(b[0] for b in burst) < 0.2 and burst[-1][1] > 0.8
    s.reset()
    for ti in t[:5000]:
        s.update(h, (0.0, 1e-4 * np.sin(6.0 * ti), 0.0, 0.0), 1e-8)
    slow = [s.update(h, (0.0, 0.2 * np.sin(2 * np.pi * 0.7 * ti), 0.0, 0.0), 1e-8)
            for ti in t[:700]]  # a long swell, below the body mode: compensated
    assert slow[-1][0] > 0.8


def _event_train(s: ExcitationSchedule, h: float, period: float, f_event: float,
                 f_after: float) -> np.ndarray:
    """kappa over five sharp events (0.15 s at f_event) each followed by a decaying
    oscillation at f_after until the next one, on a quiet road."""
    kappa = []
    for ti in np.arange(0.0, 2.0, h):  # a quiet road first
        kappa.append(s.update(h, (0.0, 1e-4 * np.sin(6.0 * ti), 0.0, 0.0), 1e-8)[0])
    for _ in range(5):
        for ti in np.arange(0.0, period, h):
            v = (0.4 * np.sin(2 * np.pi * f_event * ti) if ti < 0.15 else
                 0.05 * np.exp(-(ti - 0.15) / 0.5) * np.sin(2 * np.pi * f_after * ti))
            kappa.append(s.update(h, (0.0, v, 0.0, 0.0), 1e-8)[0])
    return np.array(kappa)


def test_a_train_of_sharp_events_is_not_compensated():
    """Sharp events in a row on a quiet road (a train of speed bumps): the body's
    low-frequency aftermath of one is the run-up to the next, so nothing is compensated
    there (the kurtosis of v stands far above a random road's 3); without the
    impulsiveness feature (kurt0 above any kurtosis reached) the aftermath arms kappa and the
    next event meets it."""
    h = 1e-3
    k = _event_train(ExcitationSchedule(), h, 1.44, 7.0, 1.3)
    assert k.max() < 0.25
    k_off = _event_train(ExcitationSchedule(kurt0=1e6, kurt1=2e6), h, 1.44, 7.0, 1.3)
    assert k_off.max() > 0.9


@pytest.mark.parametrize("kw, name", [({"tau_short": 0.0}, "tau_short"),
                                      ({"r0": 0.5, "r1": 0.5}, "r1"),
                                      ({"phi0": 0.5, "phi1": 0.4}, "phi1"),
                                      ({"snr0": 5.0, "snr1": 5.0}, "snr1"),
                                      ({"tau_release": 0.0}, "tau_release"),
                                      ({"kurt0": 9.0, "kurt1": 8.0}, "kurt1"),
                                      ({"phi_long0": 0.5, "phi_long1": 0.5}, "phi_long1"),
                                      ({"f_hp": -1.0}, "f_hp")])
def test_bad_schedule_parameters(kw, name):
    with pytest.raises(ValueError, match=name):
        ExcitationSchedule(**kw)


def test_state_roundtrip_bit_identical(art):
    c, e = ctrl(art, True), FafeEstimator(art.observer, TABLE1)
    for k in range(20):
        x = (0.01 * k, 0.1, 0.0, -0.1)
        c.step(1e-3, x, 0.2, 0.7)
        e.step(1e-3, 0.01, 0.2, 500.0)
    sc, se = c.get_state(), e.get_state()
    assert set(sc["schedule"]) == {"e_s", "e_l", "e_hp", "v_hp", "v_prev", "kappa", "e_4",
                                   "e_hpl"}
    assert se["hold"] > 0.0  # the gate's hold timer is part of the saved state
    assert "s_road" in se and "P_road" in se  # and the smooth-road filter
    json.dumps(sc)
    json.dumps(se)
    c.step(1e-3, (0.1, 0.1, 0.0, 0.0), 0.1, 0.5)
    e.step(1e-3, 0.02, 0.1, 300.0)
    after = (c.get_state(), e.get_state())
    c.set_state(sc)
    e.set_state(se)
    c.step(1e-3, (0.1, 0.1, 0.0, 0.0), 0.1, 0.5)
    e.step(1e-3, 0.02, 0.1, 300.0)
    assert (c.get_state(), e.get_state()) == after
    with pytest.raises(ValueError, match="eta"):
        c.set_state({**sc, "eta": [0.0]})
    with pytest.raises(ValueError, match="finite"):
        c.set_state({**sc, "F_req": float("nan")})


def test_alpha_hat_defined_at_zero_force(art):
    e = FafeEstimator(art.observer, TABLE1)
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
    """The paper's claims on its scenario (Figs. 6, 8) and the base design against c0."""
    nom = metrics(simulate(art, alpha=0.5, mode="nominal"))
    ftc = metrics(simulate(art, alpha=0.5, mode="ftc"))
    assert ftc["peak_zs"] < nom["peak_zs"] and ftc["peak_zdef"] < nom["peak_zdef"]
    nh = metrics(simulate(art, alpha=1.0, mode="nominal"))
    pc = metrics(simulate(art, alpha=1.0, mode="passive", passive_c=TABLE1.c0))
    assert nh["rms_zs_ddot"] <= 0.9 * pc["rms_zs_ddot"]


def test_alpha_identified_during_bump(art):
    """The smooth-road prior identifies alpha while the bump is on (0.71 at its end); with it
    the FTC beats nominal on the paper's scenario (measured: -0.2 % peak zs, -0.9 % peak
    zdef; an oracle, alpha_hat = 0.5 from t = 0, gives -0.9 % and -4.0 %)."""
    nom = metrics(simulate(art, alpha=0.5, mode="nominal", t_end=3.0))
    r = simulate(art, alpha=0.5, mode="ftc", t_end=3.0)
    ftc = metrics(r)
    assert np.interp(1.5, r["t"], r["alpha_hat"]) < 0.75
    assert ftc["peak_zs"] < nom["peak_zs"]
    assert ftc["peak_zdef"] <= 0.995 * nom["peak_zdef"]
    # with a road rate free to move at any frequency (no smoothness prior) the gain is lost
    r = simulate(art, alpha=0.5, mode="ftc", t_end=1.6, estimator_tuning={"q_jerk": 1e12})
    sel = (r["t"] >= 1.0) & (r["t"] <= 1.5)
    assert r["alpha_hat"][sel].min() < 0.2 or np.interp(1.5, r["t"], r["alpha_hat"]) > 0.7


def test_estimator_state_validation(art):
    e = FafeEstimator(art.observer, TABLE1)
    st0 = e.get_state()
    assert set(st0) == {"s", "P", "s_det", "P_det", "s_road", "P_road", "hold"}
    with pytest.raises(ValueError, match="hold"):
        e.set_state({**st0, "hold": -1.0})
    with pytest.raises(ValueError, match="P_det"):
        e.set_state({**st0, "P_det": [[0.0] * 7] * 6})
    with pytest.raises(ValueError, match="s_road"):
        e.set_state({**st0, "s_road": [0.0] * 5})
    with pytest.raises(ValueError, match="q_jerk"):
        FafeEstimator(art.observer, TABLE1, q_jerk=0.0)
    with pytest.raises(ValueError, match="t_hold"):
        FafeEstimator(art.observer, TABLE1, t_hold=-0.1)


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
