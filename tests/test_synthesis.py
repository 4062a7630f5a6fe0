"""Synthesis: verification figures, solver-status handling, structure, reproducibility."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from fmus.core.model import TABLE1
from synthesis import artifact as art_io
from synthesis import build_artifact
from synthesis.lpv_hinf import SynthesisError, solve_checked
from synthesis.observer_theorem1 import structural_analysis
from synthesis.verify import hinf_norm, sigma_max


@pytest.fixture(scope="module")
def art() -> dict:
    a = build_artifact()
    a.pop("_wall_time_s")
    return a


def test_vertex_norms_below_bounds(art):
    v = art["verification"]
    assert art["solver"]["status"] == "optimal"
    for n, b in zip(v["vertex_hinf"], v["vertex_bound"]):
        assert 0.0 < n <= b * (1 + 1e-3)


def test_grid_certified_and_stable(art):
    v = art["verification"]
    assert len(v["grid"]) >= 51
    assert v["grid_stable"]
    assert v["grid_max_ratio"] <= 1 + 1e-3
    assert all(r["hinf"] <= r["bound"] * (1 + 1e-3) for r in v["grid"])


def test_controller_beats_passive_at_body_mode(art):
    assert art["verification"]["body_mode_reduction"] >= 0.3


def test_hinf_norm_matches_dense_sweep():
    A = np.array([[0.0, 1.0], [-100.0, -2.0]])
    B = np.array([[0.0], [100.0]])
    C = np.array([[1.0, 0.0]])
    n, _ = hinf_norm(A, B, C)
    w = np.linspace(1.0, 20.0, 200001)
    assert n == pytest.approx(np.max(sigma_max(A, B, C, w)), rel=1e-5)
    assert n == pytest.approx(1.0 / (2 * 0.1 * np.sqrt(1 - 0.01)), rel=1e-5)


def test_infeasible_problem_gives_clear_error():
    x = cp.Variable()
    prob = cp.Problem(cp.Minimize(x), [x >= 1, x <= 0])
    with pytest.raises(SynthesisError, match="expected 'optimal'"):
        solve_checked(prob, "deliberately infeasible")


def test_structural_findings():
    s = structural_analysis(TABLE1)
    assert s["rank_CE"] == 1 and s["rank_CB1"] == 1 and s["rank_C_B1_E"] == 1
    assert s["observable_A_C"] and s["T2_exists"]
    assert s["C_T1_E_is_zero"]
    assert not s["detectable_T1A_C"]
    zb = np.array(s["zeros_A_B1_C"])
    assert len(zb) == 2 and np.allclose(zb, 0.0)
    ze = np.array(s["zeros_A_E_C"])
    assert np.any(np.isclose(np.abs(ze[:, 1]), 24.4, atol=0.05) & np.isclose(ze[:, 0], 0.0))


def test_theorem1_reported_infeasible(art):
    th = art["verification"]["theorem1"]
    assert th["feasible"] is False
    assert "cannot be satisfied" in th["reason"]


def test_artifact_reproducible(art, tmp_path):
    again = build_artifact()
    again.pop("_wall_time_s")
    assert art_io.dumps(art) == art_io.dumps(again)
    path = art_io.write(art, tmp_path / "a.json")
    assert art_io.read(path)["schema_version"] == 1


def test_committed_artifact_is_current(art):
    assert art_io.dumps(art) == art_io.DEFAULT_PATH.read_text()
