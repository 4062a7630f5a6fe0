"""Synthesis: verification figures, solver-status handling, structure, reproducibility."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys

import cvxpy as cp
import numpy as np
import pytest

from fmus import provenance
from fmus.core.model import TABLE1
from synthesis import artifact as art_io
from synthesis import build_artifact, certificate, pipeline
from synthesis import generalized_plant as gp
from synthesis.lpv_hinf import SynthesisError, solve_checked
from synthesis.observer_theorem1 import structural_analysis
from synthesis.verify import hinf_norm, sigma_max


@pytest.fixture(scope="module")
def art() -> dict:
    a = build_artifact()
    a.pop("_wall_time_s")
    return a


@pytest.mark.slow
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


def test_grid_spans_the_whole_rho_range(art):
    v, c = art["verification"], art["controller"]
    rhos = [r["rho"] for r in v["grid"]]
    assert rhos[0] == c["rho_min"] and rhos[-1] == c["rho_max"]
    assert np.all(np.diff(rhos) > 0)
    # the summary is computed from the grid as stored, not from the vertices
    assert v["grid_max_ratio"] == max(r["hinf"] / r["bound"] for r in v["grid"])
    assert v["grid_stable"] == all(r["stable"] for r in v["grid"])


# A 4-state, single-input loop whose vertex gains both stabilise it while their average
# does not (single-input stabilising gains are not a convex set from 4 states on).
_A4 = np.array([[-0.6, -2.2, -2.4, 0.4], [2.9, 0.0, 0.2, -1.3], [-1.0, 2.0, -2.0, -4.7],
                [2.4, 3.5, 1.7, 0.6]])
_K0 = np.array([[-21.9, -12.4, 1.6, 5.6]])
_K1 = np.array([[-5.5, -13.4, 33.7, -6.7]])


def _plant4() -> gp.GeneralizedPlant:
    z = np.zeros((1, 4))
    return gp.GeneralizedPlant(A=_A4, B1=np.array([[0.0], [1.0], [0.0], [0.0]]),
                               B2=np.array([[1.0], [0.0], [0.0], [0.0]]),
                               C1a=np.array([[0.0, 0.0, 1.0, 0.0]]), C1b=z,
                               D12=np.zeros((1, 1)), D11=np.zeros((1, 1)))


def test_grid_finds_an_unstable_point_inside_the_range():
    """Both vertices stable, the middle of the range not: a check over the vertices only
    (or a hard-wired value) would report the grid stable with a finite ratio."""
    g = _plant4()
    for K in (_K0, _K1):
        assert np.max(np.linalg.eigvals(_A4 + g.B2 @ K).real) < 0
    grid = pipeline.verification_grid(g, _K0, _K1, (10.0, 10.0), 0.01, 1.0, n=21)
    s = pipeline.grid_summary(grid)
    assert grid[0]["stable"] and grid[-1]["stable"]
    assert not s["grid_stable"]
    assert s["grid_max_ratio"] == float("inf")
    bad = [r["rho"] for r in grid if not r["stable"]]
    assert bad and 0.01 < min(bad) and max(bad) < 1.0


def test_grid_max_ratio_is_the_worst_point_wherever_it_lies():
    grid = [{"rho": 0.0, "hinf": 1.0, "bound": 2.0, "stable": True},
            {"rho": 0.5, "hinf": 1.9, "bound": 2.0, "stable": True},
            {"rho": 1.0, "hinf": 0.5, "bound": 2.0, "stable": True}]
    assert pipeline.grid_summary(grid) == {"grid_max_ratio": 0.95, "grid_stable": True}
    grid[1]["stable"] = False
    assert pipeline.grid_summary(grid)["grid_stable"] is False


def test_road_offset_moves_nothing_at_dc(art):
    """Road-rate disturbance: a constant road height is an equilibrium (|zr -> zdef| -> 0)."""
    from synthesis.verify import freq_response

    K0 = np.array(art["controller"]["K_rho_min"])[None, :]
    A, B, C, D = gp.physical_channels(TABLE1, pipeline.DEFAULT_WEIGHTS, K0)
    G = np.abs(freq_response(A, B, C, np.array([1e-4, 2 * np.pi * 0.1]), D)[:, 2, 0])
    assert G[0] < 1e-3 and G[0] < G[1]


@pytest.mark.slow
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
    assert s["undetectable_modes_T1A_C"] == [[0.0, 0.0]]  # one mode, however LAPACK splits it
    zb = np.array(s["zeros_A_B1_C"])
    assert len(zb) == 2 and np.allclose(zb, 0.0)
    ze = np.array(s["zeros_A_E_C"])
    assert np.any(np.isclose(np.abs(ze[:, 1]), 24.4, atol=0.05) & np.isclose(ze[:, 0], 0.0))


def test_theorem1_reported_infeasible(art):
    th = art["verification"]["theorem1"]
    assert th["feasible"] is False
    assert "cannot be satisfied" in th["reason"]


@pytest.mark.slow
def test_artifact_reproducible(art, tmp_path):
    again = build_artifact()
    again.pop("_wall_time_s")
    assert art_io.dumps(art) == art_io.dumps(again)
    path = art_io.write(art, tmp_path / "a.json")
    assert art_io.read(path)["schema_version"] == 1


# -- the committed artifact, judged by what it certifies ----------------------------------
@pytest.fixture(scope="module")
def committed() -> dict:
    return art_io.read()


def test_committed_artifact_certifies(committed):
    """Its gains give what it claims: every frozen rho stable within its bound, the stored
    figures those of the gains, the structural analysis that of the model."""
    assert certificate.certify(committed) == []


def test_fresh_synthesis_is_the_committed_design(art, committed):
    """A synthesis in this environment (any solver release) certifies and gives the same
    design: certified figures and closed-loop bump metrics within the stated tolerances."""
    fresh = json.loads(art_io.dumps(art))
    assert certificate.certify(fresh) == []
    assert certificate.compare(committed, fresh) == []
    assert certificate.compare_bump(certificate.bump_metrics(committed),
                                    certificate.bump_metrics(fresh)) == []


@pytest.mark.slow
def test_committed_artifact_is_current_in_the_locked_environment(committed, tmp_path):
    """In the environment of constraints.txt, on the OpenBLAS kernel that made it, the
    synthesis gives the committed bytes. The same versions round differently on another
    kernel (Haswell's and SkylakeX's gains differ in the 3rd digit, within what the
    certificate allows), so the synthesis runs here with ``OPENBLAS_CORETYPE`` set to the
    artifact's kernel, which any CPU that has its instructions can run."""
    env = provenance.environment()
    if not env.locked:
        pytest.skip("exact comparison only in the locked environment; this one differs: "
                    + "; ".join(env.lock_mismatches))
    assert committed["environment"]["lock_sha256"] == env.lock_sha256, (
        "constraints.txt changed since the artifact was made: semiactive-ftc synthesize "
        "--out synthesis/artifact.json")
    kernel = committed["environment"]["blas_kernel"]
    script = ("import sys; from fmus import provenance; from synthesis import artifact, "
              "build_artifact\nif provenance.blas_kernel() != sys.argv[2]: sys.exit(3)\n"
              "a = build_artifact(); a.pop('_wall_time_s')\n"
              "open(sys.argv[1], 'w').write(artifact.dumps(a))")
    out = tmp_path / "artifact.json"
    r = subprocess.run([sys.executable, "-c", script, str(out), kernel], capture_output=True,
                       text=True, timeout=900, env=dict(os.environ, OPENBLAS_CORETYPE=kernel))
    if r.returncode == 3:
        pytest.skip(f"this CPU cannot run the artifact's OpenBLAS kernel {kernel}")
    assert r.returncode == 0, r.stderr
    assert out.read_text() == art_io.DEFAULT_PATH.read_text(), (
        f"the synthesis on kernel {kernel} does not give the committed bytes")


@pytest.mark.slow
def test_certificate_names_a_planted_figure(committed):
    planted = copy.deepcopy(committed)
    planted["verification"]["vertex_bound"][0] = 4.0  # below the gain's norm 4.218
    planted["controller"]["gamma_bound"][0] = 4.0
    found = certificate.certify(planted)
    assert any("vertex rho_min" in f and "vertex_bound = 4" in f for f in found), found
    assert any(f.startswith("grid:") for f in found)
    assert any("vertex_bound[0]" in f for f in certificate.compare(committed, planted))
    planted = copy.deepcopy(committed)
    planted["verification"]["passive_level"] *= 1.01
    assert [f for f in certificate.compare(committed, planted)
            if f.startswith("passive_level")], "a 1 % passive level change passed"
    planted = copy.deepcopy(committed)
    planted["verification"]["grid_max_ratio"] = 0.9
    assert any(f.startswith("grid_max_ratio") for f in certificate.certify(planted))
    planted = copy.deepcopy(committed)
    planted["solver"]["status"] = "optimal_inaccurate"
    assert any("solver status" in f for f in certificate.certify(planted))


def _with_gains(art: dict, scale0: np.ndarray, scale1: np.ndarray) -> dict:
    """``art`` with its gains multiplied elementwise and its figures recomputed from them,
    as a synthesis that returned these gains would store them."""
    out = copy.deepcopy(art)
    c = out["controller"]
    c["K_rho_min"] = (np.asarray(c["K_rho_min"]) * scale0).tolist()
    c["K_rho_max"] = (np.asarray(c["K_rho_max"]) * scale1).tolist()
    f = certificate.recomputed_figures(out)
    out["verification"].update({k: f[k] for k in ("vertex_hinf", "grid", "grid_max_ratio",
                                                  "grid_stable", "body_mode_reduction")})
    return json.loads(art_io.dumps(out))


@pytest.mark.slow
def test_gains_perturbed_like_another_solver_release_pass(committed):
    """Gains 0.5 % off in every component (another optimum of the same LMI would differ by
    that much in its small components) still certify and give the same closed loop."""
    rng = np.random.default_rng(20261222)
    n = len(committed["controller"]["K_rho_min"])
    other = _with_gains(committed, 1 + 5e-3 * rng.uniform(-1, 1, n),
                        1 + 5e-3 * rng.uniform(-1, 1, n))
    assert certificate.certify(other) == []
    assert certificate.compare(committed, other) == []
    assert certificate.compare_bump(certificate.bump_metrics(committed),
                                    certificate.bump_metrics(other)) == []


@pytest.mark.slow
def test_gains_that_change_the_closed_loop_fail_with_the_figure(committed):
    n = len(committed["controller"]["K_rho_min"])
    other = _with_gains(committed, np.full(n, 0.7), np.ones(n))
    found = certificate.compare_bump(certificate.bump_metrics(committed),
                                     certificate.bump_metrics(other))
    assert any(f.startswith("bump nominal ") for f in found), found
    assert certificate.compare(committed, other) + certificate.certify(other)


def test_artifact_records_its_environment(committed):
    env = committed["environment"]
    assert env["python"].count(".") == 2 and env["lock_sha256"]
    assert env["blas_kernel"] not in ("", "unknown")
    for name in ("cvxpy", "clarabel", "numpy", "scipy"):
        assert env["packages"][name], name


def test_figures_go_where_asked(tmp_path, committed):
    pipeline._write(committed, tmp_path / "a" / "artifact.json", True, tmp_path / "figs")
    assert (tmp_path / "a" / "artifact.json").is_file()
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["bode.png",
                                                                     "level_scan.png"]


@pytest.mark.slow
def test_synthesize_writes_a_new_file_by_default(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = art_io.DEFAULT_PATH.read_bytes()
    assert pipeline.main_synthesize(["--json"]) == 0
    assert (tmp_path / "results" / "synthesis" / "artifact.json").is_file()
    assert (tmp_path / "results" / "synthesis" / "bode.png").is_file()
    assert art_io.DEFAULT_PATH.read_bytes() == before
