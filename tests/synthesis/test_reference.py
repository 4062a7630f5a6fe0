"""The co-simulation against the monolithic reference (same cores, one process)."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.build import ARTIFACT
from master.app import convergence
from master.engine.cosim import simulate
from master.scenarios import PLANT_OUTPUTS, bump_system
from synthesis.artifact import load
from synthesis.closed_loop import simulate as monolithic


@pytest.mark.parametrize("mode", ["nominal", "ftc"])
def test_fmus_add_nothing_at_the_same_step(fmu_dir, mode):
    """Same cores, same step, same Gauss-Seidel order: the FMU wrappers and the master
    reproduce the in-process loop to rounding."""
    res = simulate(bump_system(fmu_dir, 0.5, mode == "ftc", mode), 6.0, 1e-3)
    ref = monolithic(load(ARTIFACT), alpha=0.5, mode=mode, h=1e-3)
    ref["zdef_dot"] = ref["zs_dot"] - ref["zus_dot"]
    # every recorded plant output, signed, and the estimator's and controller's outputs
    cols = [(f"plant.{v}", v) for v in PLANT_OUTPUTS]
    cols += [("estimator.alpha_hat", "alpha_hat"), ("estimator.f_hat", "f_hat")]
    cols += [(f"controller.{v}", v) for v in ("F_req", "u", "rho", "eps")]
    for col, key in cols:
        np.testing.assert_allclose(res[col], ref[key], rtol=1e-9, atol=1e-9, err_msg=col)


def test_plant_accelerations_are_the_derivatives_of_the_velocities(fmu_dir):
    """Signed, and independent of how the core computes them: zs_ddot = d zs_dot / dt and
    zus_ddot = d zus_dot / dt (central differences of the recorded velocities)."""
    res = simulate(bump_system(fmu_dir, 0.5, True, "ftc"), 3.0, 1e-3)
    t = res["time"]
    for v in ("zs", "zus"):
        num = np.gradient(res[f"plant.{v}_dot"], t)
        acc = res[f"plant.{v}_ddot"]
        scale = np.max(np.abs(acc))
        assert scale > 1.0  # the bump moves both masses
        # F_req jumps from step to step and the damper saturates, so the difference
        # quotient and the sampled acceleration agree only to some % of the peak (seen:
        # 1.2 % body, 7.5 % wheel); a sign flip or the other mass's acceleration fails
        assert np.max(np.abs(num[1:-1] - acc[1:-1])) < 0.1 * scale, v
        assert np.corrcoef(num[1:-1], acc[1:-1])[0, 1] > 0.999, v


@pytest.fixture(scope="module", params=["nominal", "ftc"])
def study(request, fmu_dir):
    return convergence.study(fmu_dir, alpha=0.5, mode=request.param,
                             steps=(2e-3, 1e-3, 5e-4))


def test_one_ms_within_one_percent_of_the_fine_reference(study):
    row = [r for r in study["rows"] if r["step"] == 1e-3][0]
    for key in ("peak_zs", "peak_zdef", "alpha_hat_final"):
        assert row[f"rel_err_{key}"] <= 0.01, (study["mode"], key, row)


def test_error_shrinks_with_the_step(study):
    errs = [r["max_err_zs"] for r in study["rows"]]
    assert errs[0] > errs[1] > errs[2], errs
    assert study["rows"][-1]["order_zs"] > 0.7
