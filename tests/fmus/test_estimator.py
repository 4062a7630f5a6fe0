"""FafeEstimator FMU, driven through fmpy with trajectories of a known fault."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.core.model import TABLE1
from fmus.core.quarter_car import QuarterCar
from fmus.core.road import bump
from tests.fmu_driver import Driver

H = 1e-3


def _trajectory(alpha: float, c: float = TABLE1.c0, t_end: float = 6.0):
    """The bump with a passive request F_req = c zdef_dot and a damper of efficiency alpha."""
    car = QuarterCar()
    rows = []
    for k in range(round(t_end / H)):
        zr, zr_dot = bump(k * H, 0.03, 1.0, 0.5)
        x = car.x
        v = x[1] - x[3]
        F = c * v
        rows.append((x[0] - x[2], v, F))
        car.step(H, zr, zr_dot, F, alpha)
    return np.array(rows)


def _estimate(fmu_dir, traj):
    out = []
    with Driver(fmu_dir / "FafeEstimator.fmu") as d:
        for zdef, v, F in traj:
            d.set(zdef=zdef, zdef_dot=v, F_req=F)
            out.append(d.get("alpha_hat", "f_hat"))
            d.step(H)
    return np.array(out)


@pytest.mark.parametrize("alpha", [0.5, 0.8])
def test_converges_to_the_true_efficiency(fmu_dir, alpha):
    est = _estimate(fmu_dir, _trajectory(alpha))
    t = np.arange(len(est)) * H
    a = est[:, 0]
    assert np.all((a >= 0.0) & (a <= 1.0))
    assert abs(a[-1] - alpha) < 0.01
    assert np.all(np.abs(a[t >= 2.5] - alpha) <= 0.05)


def test_fault_force_matches_definition_and_rest_is_uninformative(fmu_dir):
    traj = _trajectory(0.5)
    est = _estimate(fmu_dir, traj)
    # at rest (t < 1 s) nothing is excited: alpha stays at its initial guess
    assert np.all(est[: round(0.99 / H), 0] == est[0, 0])
    # f_hat = (alpha_hat - 1) * Fc, Fc = proj_D(F_req) = F_req for c0 inside D
    np.testing.assert_allclose(est[:, 1], (est[:, 0] - 1.0) * traj[:, 2], atol=1e-9)


def test_zero_force_gives_no_blow_up(fmu_dir):
    with Driver(fmu_dir / "FafeEstimator.fmu") as d:
        for k in range(200):
            d.set(zdef=1e-3 * np.sin(k * 0.05), zdef_dot=0.0, F_req=0.0)
            a, f = d.get("alpha_hat", "f_hat")
            assert 0.0 <= a <= 1.0 and f == 0.0
            d.step(H)
