"""LpvFtcController FMU, driven through fmpy: rho(eps), vertex gains, modes, finiteness."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fmus.build import ARTIFACT
from fmus.core.lpv_controller import DEFAULT_MU, LpvController
from fmus.core.model import TABLE1
from tests.fmu_driver import Driver

OUT = ("F_req", "u", "rho", "eps")
X = ("zs", "zs_dot", "zus", "zus_dot")


def _ctrl(fmu_dir, **params):
    return Driver(fmu_dir / "LpvFtcController.fmu", params)


@pytest.mark.parametrize("factor, expected", [
    (0.0, 0.01), (0.5, 0.01), (1.0, 0.01), (1.25, 0.2575), (1.5, 0.505), (1.75, 0.7525),
    (2.0, 1.0), (3.0, 1.0)])
def test_rho_of_eps_at_and_between_breakpoints(fmu_dir, factor, expected):
    """Fd = c0 v at rest; FTC domain alpha_hat*D with alpha_hat = 0.2 misses it by
    eps = (c0 - 0.2 c_max) v, so v sets eps = factor * mu exactly (eq. 13-14)."""
    a = 0.2
    v = factor * DEFAULT_MU / (TABLE1.c0 - a * TABLE1.c_max)
    with _ctrl(fmu_dir, fault_tolerant=True) as d:
        d.set(zs_dot=v, zdef_dot=v, alpha_hat=a)
        F_req, u, rho, eps = d.get(*OUT)
    assert u == 0.0
    assert eps == pytest.approx(factor * DEFAULT_MU, rel=1e-12, abs=1e-9)
    assert rho == pytest.approx(expected, rel=1e-12)
    assert F_req == pytest.approx(TABLE1.c0 * v / a, rel=1e-12)


@pytest.mark.parametrize("alpha_hat, vertex", [(1.0, "K_rho_min"), (0.2, "K_rho_max")])
def test_convex_combination_at_both_vertices(fmu_dir, alpha_hat, vertex):
    """One step from rest with a state x: the FMU's u equals the core's with K = K(vertex)."""
    design = json.loads(ARTIFACT.read_text())["controller"]
    x = (0.01, 0.1, 0.0, -0.2)
    v = x[1] - x[3]
    with _ctrl(fmu_dir, fault_tolerant=True) as d:
        d.set(**dict(zip(X, x)), zdef_dot=v, alpha_hat=alpha_hat)
        rho0 = d.get("rho")[0]
        d.step(1e-3)
        u = d.get("u")[0]
    assert rho0 == (0.01 if vertex == "K_rho_min" else 1.0)
    ref = LpvController(design, TABLE1, mu=DEFAULT_MU, rho_min=0.01, rho_max=1.0,
                        fault_tolerant=True)
    np.testing.assert_array_equal(ref.gain(rho0), np.array(design[vertex]).reshape(-1))
    ref.step(1e-3, x, v, alpha_hat)
    assert u == pytest.approx(ref.outputs(x, v, alpha_hat)[1], rel=1e-12)
    assert abs(u) > 1e-3


def test_modes_differ_only_where_they_should(fmu_dir):
    """With alpha_hat = 1 nominal and FTC are identical; with alpha_hat < 1 only FTC
    changes its domain (eps) and its request (F_req = Fd / alpha_hat)."""
    rng = np.random.default_rng(5)
    xs = rng.normal(size=(300, 4)) * [0.01, 0.2, 0.005, 0.3]
    runs = {}
    for ftc in (False, True):
        for ah in (1.0, 0.6):
            rows = []
            with _ctrl(fmu_dir, fault_tolerant=ftc) as d:
                for x in xs:
                    d.set(**dict(zip(X, x)), zdef_dot=x[1] - x[3], alpha_hat=ah)
                    rows.append(d.get(*OUT))
                    d.step(1e-3)
            runs[ftc, ah] = np.array(rows)
    np.testing.assert_array_equal(runs[False, 1.0], runs[True, 1.0])
    np.testing.assert_array_equal(runs[False, 0.6], runs[False, 1.0])  # nominal ignores it
    ftc, nom = runs[True, 0.6], runs[False, 0.6]
    assert np.any(ftc[:, 3] > nom[:, 3] + 1.0)  # smaller domain: larger eps
    assert np.any(np.abs(ftc[:, 0] - nom[:, 0]) > 1.0)
    # the filter state evolves with rho, so compare the request with its own u
    Fd = TABLE1.c0 * (xs[:, 1] - xs[:, 3]) + ftc[:, 1]
    np.testing.assert_allclose(ftc[:, 0], Fd / 0.6, rtol=1e-12, atol=1e-9)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.floats(-0.2, 0.2), st.floats(-2, 2), st.floats(-0.1, 0.1),
                          st.floats(-5, 5), st.floats(0.0, 1.0)), min_size=5, max_size=30),
       st.booleans())
def test_request_always_finite(fmu_dir, samples, ftc):
    with _ctrl(fmu_dir, fault_tolerant=ftc) as d:
        for zs, vs, zus, vus, ah in samples:
            d.set(zs=zs, zs_dot=vs, zus=zus, zus_dot=vus, zdef_dot=vs - vus, alpha_hat=ah)
            out = d.get(*OUT)
            assert all(math.isfinite(v) for v in out)
            assert 0.01 <= out[2] <= 1.0 and out[3] >= 0.0
            d.step(1e-3)
