"""The whole synthesis: LMI (18) with per-vertex levels, verification, Theorem 1 analysis,
estimator design, artifact, Bode plots. ``synthesize`` and the CLI hook ``main_synthesize``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmus import provenance
from fmus.core.design import ControllerDesign
from fmus.core.model import TABLE1, QuarterCarParameters
from fmus.errors import OutputError

from . import artifact as art_io
from . import estimator_design, observer_theorem1
from . import generalized_plant as gp
from .lpv_hinf import VertexLmi
from .verify import freq_response, hinf_norm, is_stable
from .weights import DEFAULT_WEIGHTS, LEVEL_CAP, POLE_RADIUS, Weights

SCAN_CAPS = (1.0, 1.05, 1.1, 1.2, 1.5)
N_GRID = 51


def _gain_at(A, B, C, D, w: float, row: int = 0) -> float:
    return float(abs(freq_response(A, B, C, np.array([w]), D)[0, row, 0]))


def _band_peak(A, B, C, D, f_lo: float, f_hi: float, row: int) -> float:
    w = 2 * np.pi * np.linspace(f_lo, f_hi, 200)
    return float(np.max(np.abs(freq_response(A, B, C, w, D)[:, row, 0])))


def controller_design(p: QuarterCarParameters, w: Weights, K0: np.ndarray,
                      K1: np.ndarray, gam) -> ControllerDesign:
    """artifact["controller"]: what the controller core needs (fmus/core/lpv_controller.py).

    The weighting filters run on the measured signals: B_eta has one column per plant state
    (zt drives q_zt, zdef drives q_zdef) and one for zs_ddot (drives q_zs), which in the
    generalized plant is the model's a_row xi."""
    g = gp.build(p, w)
    n_eta = gp.N_XI - gp.N_PLANT
    A_eta = g.A[4:, 4:].copy()
    B_eta = np.zeros((n_eta, gp.N_PLANT + 1))
    B_eta[:, :4] = g.A[4:, :4]
    # q_zs (eta rows 0:2) is driven by the model's zs_ddot = a_row xi in the generalized
    # plant; the controller drives it by the measured zs_ddot instead
    a_row = g.A[1, :]
    bq = gp.comfort_filter(w)[1]
    A_eta[0:2, :] -= np.outer(bq, a_row[4:])
    B_eta[0:2, :4] -= np.outer(bq, a_row[:4])
    B_eta[0:2, 4] = bq
    return ControllerDesign(
        state_order=tuple(gp.STATE_NAMES), force_unit=w.force_unit, rho_min=w.rho_min,
        rho_max=w.rho_max, c_base=gp.base_damping(p, w), c0=p.c0, A_eta=A_eta, B_eta=B_eta,
        B_eta_v=g.B2[4:, 0], K_rho_min=K0[0], K_rho_max=K1[0],
        gamma_bound=(float(gam[0]), float(gam[1])))


def verification_grid(g: gp.GeneralizedPlant, K0: np.ndarray, K1: np.ndarray, gam,
                      rho_min: float, rho_max: float, n: int = N_GRID) -> list[dict]:
    """Frozen-rho check: closed-loop stability and independent H-inf norm vs the bound
    interpolated from the vertex levels, on ``n`` rho evenly spaced over the whole range."""
    grid = []
    for rho in np.linspace(rho_min, rho_max, n):
        K = gp.interpolate(K0, K1, rho, rho_min, rho_max)
        A, B, C, _ = gp.closed_loop(g, K, rho)
        lam = (rho - rho_min) / (rho_max - rho_min)
        bound = float(np.sqrt((1 - lam) * gam[0] ** 2 + lam * gam[1] ** 2))
        norm = hinf_norm(A, B, C)[0]
        grid.append({"rho": float(rho), "hinf": norm, "bound": bound, "stable": is_stable(A),
                     "max_abs_pole": float(np.max(np.abs(np.linalg.eigvals(A))))})
    return grid


def grid_summary(grid: list[dict]) -> dict:
    """grid_max_ratio (largest norm / bound over every grid point) and grid_stable."""
    return {"grid_max_ratio": max(r["hinf"] / r["bound"] for r in grid),
            "grid_stable": all(r["stable"] for r in grid)}


class Stages:
    """A progress bar of the synthesis' stages on stderr (tqdm), shown only when stderr is
    a terminal; ``stage(name)`` marks the previous stage done and names the next."""

    def __init__(self, total: int, enabled: bool | None = None):
        self.bar = None
        if sys.stderr.isatty() if enabled is None else enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc="synthesize", leave=False, file=sys.stderr,
                            bar_format="{desc}: {n}/{total} [{elapsed}] {postfix}")
        self.started = False

    def stage(self, name: str) -> None:
        if self.bar is not None:
            if self.started:
                self.bar.update(1)
            self.started = True
            self.bar.set_postfix_str(name)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


_QUIET = Stages(0, enabled=False)


@dataclass(frozen=True)
class LmiDesign:
    """LMI (18) at the two rho vertices with a common P, and the level scan around it."""

    plant: gp.GeneralizedPlant
    passive_level: float  # H-inf level of the K = 0 loop at rho_max
    scan: list[dict]  # the rho_min level for each rho_max level cap
    K0: np.ndarray  # gain at rho_min, shape (1, N_XI)
    K1: np.ndarray  # gain at rho_max
    gamma: tuple[float, float]  # the certified levels at (rho_min, rho_max)
    status: str  # the solver's status of the chosen design


def design_lmi(p: QuarterCarParameters, w: Weights, caps=SCAN_CAPS,
               stages: Stages = _QUIET) -> LmiDesign:
    """LMI (18) at the two rho vertices with a common P: the level scan and the chosen
    design (the rho_max level capped at LEVEL_CAP x the passive level)."""
    g = gp.build(p, w)
    passive_level = hinf_norm(*gp.closed_loop(g, np.zeros((1, gp.N_XI)), w.rho_max)[:3])[0]
    lmi = VertexLmi([(g, w.rho_min), (g, w.rho_max)], [False, True], POLE_RADIUS)
    scan = []
    for cap in caps:
        stages.stage(f"LMI (18), rho_max level cap {cap:g} x passive")
        _, gam, _ = lmi.solve([0.0, cap * passive_level])
        scan.append({"cap_factor": cap, "gamma_rho_min": gam[0], "gamma_rho_max": gam[1]})
    stages.stage(f"LMI (18), the design (cap {LEVEL_CAP:g} x passive)")
    (K0, K1), gam, status = lmi.solve([0.0, LEVEL_CAP * passive_level])
    return LmiDesign(g, passive_level, scan, K0, K1, (float(gam[0]), float(gam[1])), status)


def design_figures(p: QuarterCarParameters, w: Weights, K0: np.ndarray, K1: np.ndarray,
                   gam, stages: Stages = _QUIET) -> dict:
    """What a design certifies and how it compares with passive c0, computed from its
    gains and levels alone (the H-inf norms by Hamiltonian bisection, independent of the
    LMI solver): the frozen-rho grid, the vertex norms, grid_max_ratio / grid_stable, the
    body-mode reduction and the frequency-domain figures."""
    g = gp.build(p, w)
    stages.stage(f"H-inf norms and poles on {N_GRID} frozen rho")
    grid = verification_grid(g, K0, K1, gam, w.rho_min, w.rho_max)
    stages.stage("frequency responses")
    # frequency-domain comparison with passive c0 (zr [m] -> zs_ddot, zus, zdef)
    Ap, Bp, Cp, Dp = gp.passive_channels(p, p.c0)
    w_body = float(np.min(np.abs(np.linalg.eigvals(Ap))))
    cl0 = gp.physical_channels(p, w, K0)
    cl1 = gp.physical_channels(p, w, K1)
    pas = (Ap, Bp, Cp, Dp)
    freq = {
        "body_mode_rad_s": w_body,
        "zs_ddot_at_body_mode": {"rho_min": _gain_at(*cl0, w_body),
                                 "rho_max": _gain_at(*cl1, w_body),
                                 "passive_c0": _gain_at(*pas, w_body)},
        "zs_ddot_peak_4_8Hz": {"rho_min": _band_peak(*cl0, 4, 8, 0),
                               "rho_max": _band_peak(*cl1, 4, 8, 0),
                               "passive_c0": _band_peak(*pas, 4, 8, 0)},
        "zus_peak_8_16Hz": {"rho_min": _band_peak(*cl0, 8, 16, 1),
                            "rho_max": _band_peak(*cl1, 8, 16, 1),
                            "passive_c0": _band_peak(*pas, 8, 16, 1)},
        "zdef_at_0_1Hz": {"rho_min": _gain_at(*cl0, 2 * np.pi * 0.1, 2),
                          "rho_max": _gain_at(*cl1, 2 * np.pi * 0.1, 2),
                          "passive_c0": _gain_at(*pas, 2 * np.pi * 0.1, 2)},
    }
    return {"vertex_bound": [float(gam[0]), float(gam[1])],
            "vertex_hinf": [grid[0]["hinf"], grid[-1]["hinf"]],
            "grid": grid, **grid_summary(grid),
            "body_mode_reduction": 1.0 - _gain_at(*cl0, w_body) / _gain_at(*pas, w_body),
            "frequency": freq}


N_STAGES = len(SCAN_CAPS) + 5  # scan, design, grid, frequency, Theorem 1, estimator


def build_artifact(p: QuarterCarParameters = TABLE1, w: Weights = DEFAULT_WEIGHTS,
                   stages: Stages = _QUIET) -> dict:
    """Run every design step and check; returns the artifact dict (not yet rounded), with
    the environment that computed it (``fmus.provenance``)."""
    t0 = time.perf_counter()
    d = design_lmi(p, w, stages=stages)
    figures = design_figures(p, w, d.K0, d.K1, d.gamma, stages)
    stages.stage("observer, Theorem 1")
    th1 = observer_theorem1.analyse(p)
    stages.stage("estimator design")
    obs = estimator_design.design(p)
    controller = controller_design(p, w, d.K0, d.K1, d.gamma)
    verification = {"passive_level": d.passive_level, "level_cap_factor": LEVEL_CAP,
                    "level_scan": d.scan, **figures, "theorem1": th1}
    wall = time.perf_counter() - t0
    return {
        "schema_version": art_io.SCHEMA_VERSION,
        "parameters": p.as_dict(), "weights": w.as_dict(),
        "controller": controller.as_dict(), "observer": obs, "verification": verification,
        "solver": {"name": "CLARABEL", "status": d.status,
                   "pole_radius": POLE_RADIUS},
        "environment": provenance.environment().as_dict(),
        "_wall_time_s": wall,
    }


def summary(a: dict, wall: float | None = None) -> dict:
    v = a["verification"]
    return {
        "vertex_bound": v["vertex_bound"], "vertex_hinf": v["vertex_hinf"],
        "grid_max_ratio": v["grid_max_ratio"], "grid_stable": v["grid_stable"],
        "solver_status": a["solver"]["status"],
        "body_mode_reduction": v["body_mode_reduction"],
        "theorem1_feasible": v["theorem1"]["feasible"],
        "theorem1_reason": v["theorem1"]["reason"],
        "wall_time_s": wall,
    }


def synthesize(out: Path | None = art_io.DEFAULT_PATH, plots: bool = True,
               figures: Path | None = None) -> dict:
    """Run the synthesis, write the artifact and the Bode plots and level scan (into
    ``figures``, default beside the artifact); return the summary."""
    t0 = time.perf_counter()
    stages = Stages(N_STAGES + (1 if out is not None and plots else 0))
    try:
        a = build_artifact(stages=stages)
        a.pop("_wall_time_s")
        wall = time.perf_counter() - t0
        if out is not None:
            stages.stage("artifact and Bode plots")
            _write(a, Path(out), plots, Path(figures) if figures else Path(out).parent)
    finally:
        stages.close()
    return summary(a, wall)


def _write(a: dict, out: Path, plots: bool, figures: Path) -> None:
    """The artifact, and in ``figures`` the Bode plots and the level scan."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        art_io.write(a, out)
    except OSError as e:
        raise OutputError(f"--out {str(out)!r}: cannot write the artifact ({e.strerror or e})"
                          ) from None
    if plots:
        figures.mkdir(parents=True, exist_ok=True)
        from .bode import plot, plot_level_scan

        p, w = TABLE1, DEFAULT_WEIGHTS
        c = ControllerDesign.from_dict(a["controller"])
        K0, K1 = c.K_rho_min[None, :], c.K_rho_max[None, :]
        curves = {"LPV rho_min": gp.physical_channels(p, w, K0),
                  "LPV rho_max": gp.physical_channels(p, w, K1)}
        for name, c in (("c_min", p.c_min), ("c0", p.c0), ("c_max", p.c_max)):
            curves[f"passive {name}"] = gp.passive_channels(p, c)
        plot(curves, figures / "bode.png")
        v = a["verification"]
        plot_level_scan(v["level_scan"], v["level_cap_factor"], v["passive_level"],
                        figures / "level_scan.png")


# where `semiactive-ftc synthesize` writes unless told otherwise: never over the committed
# artifact that the FMUs are built from (synthesis/artifact.json) by accident
DEFAULT_OUT = Path("results/synthesis/artifact.json")


def main_synthesize(argv: list[str] | None = None) -> int:
    """CLI: semiactive-ftc synthesize [--out FILE] [--figures DIR] [--json]."""
    ap = argparse.ArgumentParser(
        prog="semiactive-ftc synthesize",
        description="Run the LMI designs and their checks; write the artifact with the Bode "
        "plots and the level scan beside it (or in --figures). The FMUs are built from the "
        "committed synthesis/artifact.json: replace it only with --out "
        "synthesis/artifact.json.")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT,
                    help="artifact JSON path (default %(default)s)")
    ap.add_argument("--figures", type=Path, default=None, metavar="DIR",
                    help="folder of bode.png and level_scan.png (default: beside the "
                    "artifact; the docs' are docs/figures)")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    ns = ap.parse_args(argv)
    s = synthesize(ns.out, figures=ns.figures)  # a SemiactiveFtcError: the CLI's one line
    if ns.json:
        print(json.dumps(art_io._clean(s), sort_keys=True))
    else:
        for k, v in s.items():
            print(f"{k}: {v}")
        print(f"artifact: {ns.out}", file=sys.stderr)
    return 0
