"""End to end: `semiactive-ftc run bump` through the FMUs and the fmpy master.

These are the claims of the paper's section 5 (and of the issue's "Done when") tested on
the co-simulation as a user runs it.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from fmus.core.model import TABLE1
from master.engine.results import read_csv

RUNS = ("nominal", "ftc", "nominal_healthy", "ftc_healthy", "passive_c0",
        "passive_c0_healthy", "passive_cmin")
FIGURES = ("fig5_alpha_hat.png", "fig6_zs.png", "fig7_zus.png", "fig8_zdef.png",
           "scheduling.png", "forces.png", "healthy.png")


@pytest.fixture(scope="module")
def bump(tmp_path_factory, fmu_dir):
    out = tmp_path_factory.mktemp("bump")
    r = subprocess.run([sys.executable, "-m", "master", "run", "bump", "--out", str(out),
                        "--fmus", str(fmu_dir), "--quiet"], capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stderr
    metrics = json.loads((out / "metrics.json").read_text())["runs"]
    return out, metrics


@pytest.mark.slow
def test_every_run_and_figure_is_written(bump):
    out, metrics = bump
    assert set(metrics) == set(RUNS)
    for name in RUNS:
        res = read_csv(out / f"{name}.csv")
        assert res.complete and res.names[0] == "time" and len(res.data) == 6001
    import matplotlib.image as mpimg

    for fig in FIGURES:
        img = mpimg.imread(out / fig)
        assert img.shape[0] > 300 and img.shape[1] > 600, fig
        assert img[..., :3].std() > 0.05, fig  # not blank
    table = (out / "metrics.md").read_text()
    assert "| ftc vs nominal (%) |" in table


def test_alpha_hat_settles_by_2_5_s_with_a_50_percent_leak(bump):
    _, m = bump
    for run in ("ftc", "nominal"):
        assert m[run]["alpha_hat_settle_time"] is not None
        assert m[run]["alpha_hat_settle_time"] <= 2.5, (run, m[run])
        assert abs(m[run]["alpha_hat_final"] - 0.5) <= 0.05


def test_ftc_beats_nominal_on_peak_zs_and_zdef(bump):
    """The paper's Fig. 6 and 8."""
    _, m = bump
    assert m["ftc"]["peak_zs"] < m["nominal"]["peak_zs"]
    assert m["ftc"]["peak_zdef"] < m["nominal"]["peak_zdef"]


def test_healthy_estimate_and_controller_worth_having(bump):
    _, m = bump
    for run in ("nominal_healthy", "ftc_healthy"):
        assert abs(m[run]["alpha_hat_final"] - 1.0) <= 0.05, (run, m[run])
    assert m["nominal_healthy"]["rms_zs_ddot"] <= 0.9 * m["passive_c0_healthy"]["rms_zs_ddot"]


def test_physical_invariants_hold_in_every_run(bump):
    out, _ = bump
    for name in RUNS:
        d = read_csv(out / f"{name}.csv").data
        alpha = 1.0 if name.endswith("healthy") else 0.5
        v, F = d["plant.zdef_dot"], d["plant.F_sa"]
        lo = alpha * np.minimum(TABLE1.c_min * v, TABLE1.c_max * v)
        hi = alpha * np.maximum(TABLE1.c_min * v, TABLE1.c_max * v)
        assert np.all((F >= lo - 1e-9) & (F <= hi + 1e-9)), name
        if "estimator.alpha_hat" in d.dtype.names:
            a = d["estimator.alpha_hat"]
            assert np.all((a >= 0) & (a <= 1)), name
            assert np.all(np.isfinite(d["controller.F_req"])), name
            rho = d["controller.rho"]
            assert np.all((rho >= 0.01) & (rho <= 1.0)), name
