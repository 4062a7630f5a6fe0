"""The speed-ups that are not bit-identical stay within their stated tolerance of the
computation they replace, on whole closed-loop runs (benchmarks/README.md, "Exactness").

References, the code before the speed-ups: the plant's RK4 stage by stage
(``QuarterCar.step_stages``, bit-identical to RK4 over ``derivative``) and the paper-mode
estimator's three Kalman filters, Joseph-form correction then prediction (below). The loop
is the in-process reference loop ``synthesis.closed_loop`` (the same cores as the FMUs).
Tolerance: every signal within 1e-8 of its peak over the run. Seen: bump 1.5e-11 (rho),
2.5e-12 (alpha_hat); 20 s of ISO D with a step fault 6.7e-9 (rho, whose slope is
1/50 N: an eps 3e-7 N apart), 1.9e-9 (alpha_hat), transiently, decaying to 1e-12; 200 s of
the rough scenario (ISO D, alpha 1 <-> 0.3) 1.1e-9 (rho), 8e-10 (alpha_hat): rounding
differences are damped, not accumulated.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fmus.build import ARTIFACT
from fmus.core import fafe
from fmus.core.quarter_car import QuarterCar
from synthesis import closed_loop
from tests.joseph_kf import joseph_step

N = fafe.N
ART = json.loads(ARTIFACT.read_text())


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
            m.setattr(QuarterCar, "step", QuarterCar.step_stages)
            m.setattr(closed_loop, "FafeEstimator", JosephEstimator)
        return closed_loop.simulate(ART, **kw)


@pytest.mark.parametrize("kw", [
    dict(alpha=0.5, mode="ftc"), dict(alpha=1.0, mode="nominal"),
    dict(alpha=0.5, mode="ftc", config="realistic"),
    dict(mode="ftc", t_end=20.0, road={"profile": 2, "road_class": 4, "seed": 3},
         fault={"shape": 2, "alpha0": 1.0, "alpha1": 0.3, "t0": 8.0}),
], ids=["bump-ftc", "bump-nominal-healthy", "bump-realistic", "iso-D-step-fault"])
def test_fast_cores_within_1e_8_of_the_reference_computation(monkeypatch, kw):
    fast, ref = _run(monkeypatch, False, **kw), _run(monkeypatch, True, **kw)
    for key, want in ref.items():
        have = fast[key]
        if not np.all(np.isfinite(want)):
            np.testing.assert_array_equal(have, want, err_msg=key)
            continue
        scale = max(float(np.max(np.abs(want))), 1e-300)
        dev = float(np.max(np.abs(have - want)))
        assert dev <= 1e-8 * scale, (key, dev, scale)
    assert math.isfinite(float(fast["alpha_hat"][-1]))
