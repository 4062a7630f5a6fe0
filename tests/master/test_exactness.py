"""The speed-ups that are not bit-identical stay within their stated tolerance of the
computation they replace, on whole closed-loop runs (benchmarks/README.md, "Exactness").

References, the code before the speed-ups: the plant's Python RK4 over ``derivative``
(``QuarterCar.step_reference``; its compiled kernel is bit-identical) and the paper-mode
estimator's three Kalman filters, Joseph-form correction then prediction (below). The loop
is the in-process reference loop ``synthesis.closed_loop`` (the same cores as the FMUs).
Tolerance: every signal within 1e-8 of its peak over the bump runs (seen: 1.5e-11 in rho,
2.5e-12 in alpha_hat). On a random road the paper configuration switches (the paper
estimator's detector gate and hold, rho's dead zone of 50 N): a rounding difference can
move one switching instant by a step, after which the two computations part for a while
and join again. There the claim is that rounding differences are damped, not accumulated:
every signal within 1e-4 of its peak over the run and within 1e-9 of it over the last
second. Seen on 20 s of ISO D with a step fault (seed 3): 1.9e-5 (alpha_hat, 7.5-8.1 s),
1.5e-5 (rho), 6.7e-8 (zs), decayed to 1.0e-10 (rho) over 19-20 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.build import ARTIFACT
from fmus.core import fafe
from fmus.core.quarter_car import QuarterCar
from synthesis import closed_loop
from synthesis.artifact import load
from tests.joseph_kf import joseph_step

N = fafe.N
ART = load(ARTIFACT)


class JosephEstimator(fafe.FafeEstimator):
    """The paper-mode estimator before the speed-up: three Kalman filters (detector,
    road, output) stacked, Joseph-form correction, prediction, symmetrised, P_alpha
    capped."""

    def __init__(self, design, p, **tuning):
        super().__init__(design, p, **tuning)
        st = super().get_state()
        self.filters = [(np.array(st[k]), np.array(st[q])) for k, q in
                        (("s_det", "P_det"), ("s_road", "P_road"), ("s", "P"))]
        self.s = self.filters[2][0].tolist()

    def step(self, h, zdef, zdef_dot, F_req):
        t = self.tuning
        Fc = self.healthy_force(zdef_dot, F_req)
        R = np.diag([t["r_zdef"] ** 2, t["r_zdef_dot"] ** 2]) * (fafe.H_REF / h)
        sd = self.filters[0][0]
        z = ((zdef - sd[0]) / t["r_zdef"]) ** 2 + ((zdef_dot - sd[1]) / t["r_zdef_dot"]) ** 2
        if z > t["z_gate"]:
            self.hold = t["t_hold"] + h
        out = []
        for k, (s, P) in enumerate(self.filters):
            s, P = joseph_step(self, s, P, (zdef, zdef_dot), R, h, Fc, k == 1)
            out.append((s, P))
        if self.hold > 0.0:
            out[2] = out[1]
        self.hold = self.hold - h if self.hold - h > 1e-6 * h else 0.0
        self.filters = out
        self.s = out[2][0].tolist()


def _run(monkeypatch, reference: bool, **kw) -> dict:
    with monkeypatch.context() as m:
        if reference:
            m.setattr(QuarterCar, "step", QuarterCar.step_reference)
            m.setattr(closed_loop, "FafeEstimator", JosephEstimator)
        return closed_loop.simulate(ART, **kw)


# (run, tolerance over the run, tolerance over its last second), relative to each
# signal's peak
CASES = {
    "bump-ftc": (dict(alpha=0.5, mode="ftc"), 1e-8, 1e-8),
    "bump-nominal-healthy": (dict(alpha=1.0, mode="nominal"), 1e-8, 1e-8),
    "bump-realistic": (dict(alpha=0.5, mode="ftc", config="realistic"), 1e-8, 1e-8),
    "iso-D-step-fault": (dict(mode="ftc", t_end=20.0,
                              road={"profile": 2, "road_class": 4, "seed": 3},
                              fault={"shape": 2, "alpha0": 1.0, "alpha1": 0.3, "t0": 8.0}),
                         1e-4, 1e-9),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.slow
def test_fast_cores_agree_with_the_reference_computation(monkeypatch, case):
    kw, tol_run, tol_end = CASES[case]
    fast, ref = _run(monkeypatch, False, **kw), _run(monkeypatch, True, **kw)
    last = ref["t"] >= ref["t"][-1] - 1.0
    for key, want in ref.items():
        have = fast[key]
        if not np.all(np.isfinite(want)):
            np.testing.assert_array_equal(have, want, err_msg=key)
            continue
        scale = max(float(np.max(np.abs(want))), 1e-300)
        dev = np.abs(have - want)
        assert float(np.max(dev)) <= tol_run * scale, (key, float(np.max(dev)), scale)
        assert float(np.max(dev[last])) <= tol_end * scale, (key, float(np.max(dev[last])))
    assert math.isfinite(float(fast["alpha_hat"][-1]))
