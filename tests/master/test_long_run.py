"""Long and hostile runs: 600 s of ISO 8608 class D road with alpha switching 1 <-> 0.3,
and property tests of the same invariants on the numerical cores."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.build import ARTIFACT
from fmus.core.fafe import FafeEstimator
from fmus.core.fault import alpha_at
from fmus.core.lpv_controller import DEFAULT_MU, LpvController
from fmus.core.model import TABLE1
from fmus.core.quarter_car import QuarterCar
from master.engine.cosim import simulate
from master.scenarios import ROUGH_FAULT, ROUGH_STOP, rough_runs
from synthesis.artifact import load


def _in_domain(F, v, alpha):
    lo = alpha * np.minimum(TABLE1.c_min * v, TABLE1.c_max * v)
    hi = alpha * np.maximum(TABLE1.c_min * v, TABLE1.c_max * v)
    return (F >= lo - 1e-9) & (F <= hi + 1e-9)


@pytest.mark.slow
def test_600_s_rough_road_with_switching_fault_stays_physical(fmu_dir):
    run = rough_runs(fmu_dir)[0]
    res = simulate(run.system, ROUGH_STOP, 1e-3, output_interval=0.01)
    d = res.data
    assert res.complete and d["time"][-1] == ROUGH_STOP and len(d) == 60001
    for name in d.dtype.names:
        assert np.all(np.isfinite(d[name])), name
    assert np.max(np.abs(d["plant.zs"])) < 0.3 and np.max(np.abs(d["plant.zdef"])) < 0.2
    f = ROUGH_FAULT
    alpha = np.array([alpha_at(t, f["shape"], f["alpha0"], f["alpha1"], f["t0"], 0.0,
                               f["period"]) for t in d["time"]])
    np.testing.assert_array_equal(d["fault.alpha"], alpha)  # the fault really switched
    assert set(np.unique(alpha)) == {0.3, 1.0}
    assert np.all(_in_domain(d["plant.F_sa"], d["plant.zdef_dot"], alpha))
    a = d["estimator.alpha_hat"]
    assert np.all((a >= 0.0) & (a <= 1.0))
    assert np.all((d["controller.rho"] >= 0.01) & (d["controller.rho"] <= 1.0))


@settings(max_examples=300, deadline=None)
@given(x=st.tuples(*[st.floats(-0.5, 0.5)] * 4), F=st.floats(-1e6, 1e6),
       alpha=st.floats(0.0, 1.0), zr=st.floats(-0.2, 0.2), zr_dot=st.floats(-5, 5),
       h=st.floats(1e-5, 1e-2))
def test_plant_core_force_semi_active_and_state_finite(x, F, alpha, zr, zr_dot, h):
    car = QuarterCar(x0=x)
    v = x[1] - x[3]
    assert _in_domain(np.array(car.damper_force(v, F, alpha)), np.array(v), alpha)
    car.step(h, zr, zr_dot, F, alpha)
    assert all(math.isfinite(s) for s in car.x)


_DESIGN = load(ARTIFACT)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.1, 0.1), st.floats(-2.0, 2.0), st.floats(-1e5, 1e5)),
                min_size=1, max_size=60))
def test_estimator_core_alpha_hat_in_unit_interval(samples):
    est = FafeEstimator(_DESIGN.observer, TABLE1)
    for zdef, v, F in samples:
        est.step(1e-3, zdef, v, F)
        out = est.outputs(zdef, v, F)
        assert all(math.isfinite(o) for o in out)
        assert 0.0 <= out[1] <= 1.0


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-0.5, 0.5)] * 4, st.floats(-50.0, 50.0),
                          st.floats(0.0, 1.0)), min_size=1, max_size=60), st.booleans())
def test_controller_core_request_finite(samples, ftc):
    c = _DESIGN.controller
    ctrl = LpvController(c, TABLE1, mu=DEFAULT_MU, rho_min=c.rho_min,
                         rho_max=c.rho_max, fault_tolerant=ftc)
    for zdef, vs, zt, vus, acc, ah in samples:
        ctrl.step(1e-3, (zdef, vs, zt, vus), acc, ah)
        F, u, rho, eps = ctrl.outputs()
        assert all(math.isfinite(o) for o in (F, u, rho, eps))
        assert c.rho_min <= rho <= c.rho_max
