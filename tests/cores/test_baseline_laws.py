"""The baseline laws' core: known responses per law, the LQ gain, the FTC layer."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.core.baseline_laws import (
    LAW_IDS,
    BaselineGains,
    BaselineLaw,
    FtcLayer,
    lqr_gain,
    road_relative_model,
)
from fmus.core.lpv_controller import CompensationSchedule
from fmus.core.model import TABLE1, project

P = TABLE1
G = BaselineGains(c_sky=4000.0, c_gnd=2000.0, c_hyb=3000.0, beta=0.7, f_mix=1.5)


def _law(name: str, ftc: bool = False, full: bool = False, gains=G) -> BaselineLaw:
    layer = FtcLayer(P, ftc, CompensationSchedule() if full else None)
    return BaselineLaw(name, P, gains, layer)


def _req(name: str, x, acc: float = 0.0, alpha_hat: float = 1.0, **kw) -> float:
    law = _law(name, **kw)
    law.step(1e-3, x, acc, alpha_hat)
    return law.F_req


def test_skyhook_sign_and_clipping():
    """Fd = c_sky zs_dot, then onto D(v): inside, above c_max v, of the wrong sign."""
    v = 0.1
    assert _req("skyhook", [0, 0.02, 0, 0.02 - v]) == pytest.approx(4000 * 0.02)  # inside
    assert _req("skyhook", [0, 0.2, 0, 0.2 - v]) == pytest.approx(P.c_max * v)  # ceiling
    assert _req("skyhook", [0, -0.2, 0, -0.2 - v]) == pytest.approx(P.c_min * v)  # floor


@pytest.mark.parametrize("zs_dot, zus_dot, acc, law, hard", [
    (0.3, 0.1, 0.0, "skyhook-onoff", True), (-0.3, -0.5, 0.0, "skyhook-onoff", False),
    (0.0, -0.2, 2.0, "add", True), (0.0, -0.2, -2.0, "add", False),
    # SH-ADD: |acc| small against 2 pi f_mix |zs_dot|: skyhook's decision, else ADD's
    (0.3, 0.1, -0.5, "sh-add", True), (0.01, -0.2, -5.0, "sh-add", False),
    (0.01, -0.2, 5.0, "sh-add", True)])
def test_on_off_laws_choose_a_coefficient(zs_dot, zus_dot, acc, law, hard):
    v = zs_dot - zus_dot
    c = P.c_max if hard else P.c_min
    assert _req(law, [0.0, zs_dot, 0.0, zus_dot], acc) == pytest.approx(c * v)


def test_groundhook_and_hybrid():
    x = [0.0, 0.05, 0.0, -0.1]  # v = 0.15
    assert _req("groundhook", x) == pytest.approx(project(2000 * 0.1, 0.15, P))
    assert _req("hybrid", x) == pytest.approx(
        project(3000 * (0.7 * 0.05 + 0.3 * 0.1), 0.15, P))


def test_lq_gain_stabilises_and_solves_the_riccati_equation():
    K = lqr_gain(P, BaselineGains())
    A, B = road_relative_model(P)
    assert np.all(np.real(np.linalg.eigvals(A - B @ K[None, :])) < 0)
    # heavier weight on comfort: a smaller skyhook-like gain on zs_dot is not expected,
    # but the body-velocity gain must oppose the body's motion (F = -K x, K[1] < 0)
    assert K[1] < 0
    x = [0.01, 0.1, 0.001, -0.2]
    Fd = -float(K @ x)
    assert _req("lq", x) == pytest.approx(project(Fd, 0.3, P))


def test_ftc_layer_compensates_like_the_lpv_controllers():
    """Full compensation (ftc_law 2): F_req = proj_{alpha_hat D}(Fd) / alpha_hat, so a
    damper leaking alpha = alpha_hat delivers the healthy force; nominal ignores the
    estimate; the floor bounds the gain."""
    x = [0.0, 0.02, 0.0, -0.08]  # v = 0.1, Fd = 80 inside D
    Fd = 4000 * 0.02
    assert _req("skyhook", x, alpha_hat=0.5, ftc=True, full=True) == pytest.approx(Fd / 0.5)
    assert _req("skyhook", x, alpha_hat=0.5) == pytest.approx(Fd)
    assert _req("skyhook", x, alpha_hat=0.01, ftc=True, full=True) == pytest.approx(
        project(Fd, 0.1, P, 0.2) / 0.2)
    delivered = 0.5 * project(_req("skyhook", x, alpha_hat=0.5, ftc=True, full=True), 0.1, P)
    assert delivered == pytest.approx(Fd)


@pytest.mark.parametrize("name", list(LAW_IDS))
def test_every_law_state_round_trips(name):
    a, b = _law(name, ftc=True), _law(name, ftc=True)
    rng = np.random.default_rng(1)
    for _ in range(50):
        a.step(1e-3, rng.normal(size=4) * 0.1, rng.normal(), 0.6)
    b.set_state(a.get_state())
    x = [0.0, 0.1, 0.0, -0.1]
    a.step(1e-3, x, 0.5, 0.6)
    b.step(1e-3, x, 0.5, 0.6)
    assert a.outputs() == b.outputs() and a.kappa == b.kappa


def test_bad_law_and_gains_are_named():
    with pytest.raises(ValueError, match="law = 'sky' is not allowed"):
        _law("sky")
    with pytest.raises(ValueError, match="beta = 1.5 is not allowed"):
        _law("hybrid", gains=BaselineGains(beta=1.5))
    with pytest.raises(ValueError, match="c_sky = -1.0 is not allowed"):
        _law("skyhook", gains=BaselineGains(c_sky=-1.0))
