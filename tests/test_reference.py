"""The co-simulation against the monolithic reference (same cores, one process)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fmus.build import ARTIFACT
from master.app import convergence
from master.engine.cosim import simulate
from master.scenarios import bump_system
from synthesis.closed_loop import simulate as monolithic


@pytest.mark.parametrize("mode", ["nominal", "ftc"])
def test_fmus_add_nothing_at_the_same_step(fmu_dir, mode):
    """Same cores, same step, same Gauss-Seidel order: the FMU wrappers and the master
    reproduce the in-process loop to rounding."""
    res = simulate(bump_system(fmu_dir, 0.5, mode == "ftc", mode), 6.0, 1e-3)
    ref = monolithic(json.loads(ARTIFACT.read_text()), alpha=0.5, mode=mode, h=1e-3)
    for col, key in (("plant.zs", "zs"), ("plant.zdef", "zdef"),
                     ("estimator.alpha_hat", "alpha_hat"), ("controller.F_req", "F_req")):
        np.testing.assert_allclose(res[col], ref[key], rtol=1e-9, atol=1e-9, err_msg=col)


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
