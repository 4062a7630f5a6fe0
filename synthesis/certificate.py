"""What a synthesis artifact certifies, checked from its gains, and how two artifacts are
judged equal: by those figures and by the closed loop they give, not by the gains' bytes.

The LMI optimum is not unique in every gain direction: two solver releases return gains
that differ by up to 3 % in small components (0.08 % of the largest gain) while every
certified figure agrees to 1e-6. So an artifact is judged by

1. :func:`certify`: its own guarantees, recomputed from its gains and levels alone
   (:func:`synthesis.pipeline.design_figures`: Hamiltonian-bisection H-inf norms, poles):
   solver status optimal, every frozen rho of the grid stable with its norm within the
   bound interpolated from the vertex levels, the stored figures equal to the recomputed
   ones, the structural analysis of Theorem 1 as the model gives it;
2. :func:`compare`: its certified figures against a reference artifact's, within
   :class:`Tolerances`;
3. :func:`compare_bump`: the closed-loop bump metrics of the two (the monolithic reference
   loop, ``synthesis.closed_loop``), within :class:`Tolerances`.

Every finding names the figure that broke, its value and the limit.
"""

from __future__ import annotations

from dataclasses import dataclass

from fmus.core.design import Design

from . import closed_loop, pipeline
from .observer_theorem1 import structural_analysis
from .weights import Weights

# certified: a frozen-rho norm may exceed its interpolated bound by this relative margin
# (the bisection's and the solver's own accuracy)
BOUND_MARGIN = 1e-3
# the stored figures are what the stored gains give, to the artifact's 10 digits
SELF_CONSISTENCY = 1e-7


@dataclass(frozen=True)
class Tolerances:
    """How far two artifacts' certified figures and bump metrics may differ and still be
    the same design (relative unless named ``_abs``). Measured between the artifact of the
    lock's releases (cvxpy 1.9.4, CLARABEL 0.11.1, numpy 2.4.6, scipy 1.17.1) and one of
    earlier releases: 4e-9 on the levels, 2.3e-4 on the vertex norms, 4e-7 on the grid
    ratio, 1.7e-4 on the body-mode reduction, 3 % on single gain components."""

    level: float = 1e-3  # vertex levels gamma and the level scan
    vertex_hinf: float = 2e-3  # independent H-inf norms at the vertices
    grid_ratio_abs: float = 2e-3  # largest norm / bound over the grid
    passive_level: float = 1e-6  # the K = 0 loop: no solver involved
    body_mode_abs: float = 5e-3  # 1 - |zs_ddot / zr| at the body mode vs passive c0
    bump: float = 2e-3  # closed-loop bump metrics (peak zs, peak zdef, RMS zs_ddot, J)


DEFAULT_TOLERANCES = Tolerances()
BUMP_RUNS = {"nominal": dict(alpha=0.5, mode="nominal"), "ftc": dict(alpha=0.5, mode="ftc"),
             "nominal_healthy": dict(alpha=1.0, mode="nominal")}
BUMP_METRICS = ("peak_zs", "peak_zdef", "rms_zs_ddot", "J")


def recomputed_figures(art: dict) -> dict:
    """The certified figures of ``art`` computed again from its gains and levels."""
    d = Design.from_dict(art)
    c = d.controller
    return pipeline.design_figures(d.parameters, Weights(**art["weights"]),
                                   c.K_rho_min[None, :], c.K_rho_max[None, :],
                                   list(c.gamma_bound))


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def certify(art: dict, figures: dict | None = None) -> list[str]:
    """What is wrong with the guarantees of ``art`` (empty: it certifies). ``figures``:
    :func:`recomputed_figures` of ``art``, if already computed."""
    out = []
    if art["solver"]["status"] != "optimal":
        out.append(f"solver status {art['solver']['status']!r}, expected 'optimal'")
    f = recomputed_figures(art) if figures is None else figures
    v = art["verification"]
    for i, name in enumerate(("rho_min", "rho_max")):
        norm, bound = f["vertex_hinf"][i], v["vertex_bound"][i]
        if not norm <= bound * (1 + BOUND_MARGIN):
            out.append(f"vertex {name}: H-inf norm {norm:.6g} of its gain exceeds the "
                       f"certified level vertex_bound = {bound:.6g}")
    for r in f["grid"]:
        if not r["stable"]:
            out.append(f"grid: the closed loop at frozen rho = {r['rho']:.4g} is unstable")
        elif not r["hinf"] <= r["bound"] * (1 + BOUND_MARGIN):
            out.append(f"grid: H-inf norm {r['hinf']:.6g} at rho = {r['rho']:.4g} exceeds "
                       f"its bound {r['bound']:.6g}")
    for key in ("grid_max_ratio", "body_mode_reduction"):
        if _rel(v[key], f[key]) > SELF_CONSISTENCY:
            out.append(f"{key} = {v[key]:.10g} stored, {f[key]:.10g} from the gains")
    for i, (a, b) in enumerate(zip(v["vertex_hinf"], f["vertex_hinf"])):
        if _rel(a, b) > SELF_CONSISTENCY:
            out.append(f"vertex_hinf[{i}] = {a:.10g} stored, {b:.10g} from the gains")
    if v["grid_stable"] != f["grid_stable"]:
        out.append(f"grid_stable = {v['grid_stable']} stored, {f['grid_stable']} recomputed")
    structure = structural_analysis(Design.from_dict(art).parameters)
    for key, value in _structure_figures(structure).items():
        stored = _structure_figures(v["theorem1"]["structure"])[key]
        if stored != value:
            out.append(f"theorem1 structure {key} = {stored} stored, {value} from the model")
    if v["theorem1"]["feasible"]:
        out.append("theorem1 feasible = True: the structural analysis says it cannot be")
    return out


def _structure_figures(s: dict) -> dict:
    """The discrete findings of the structural analysis (ranks, verdicts, mode counts)."""
    return {k: s[k] for k in ("rank_CE", "rank_CB1", "rank_C_B1_E", "observable_A_C",
                              "T2_exists", "detectable_T1A_C", "C_T1_E_is_zero",
                              "undetectable_modes_T1A_C", "zeros_A_B1_C", "zeros_A_E_C")}


def compare(reference: dict, candidate: dict,
            tol: Tolerances = DEFAULT_TOLERANCES) -> list[str]:
    """The certified figures of ``candidate`` that differ from ``reference``'s beyond
    ``tol`` (empty: the same design)."""
    out = []
    rv, cv = reference["verification"], candidate["verification"]

    def rel(label: str, a: float, b: float, limit: float) -> None:
        if _rel(b, a) > limit:
            out.append(f"{label}: {b:.8g} against {a:.8g} (relative change "
                       f"{_rel(b, a):.2e}, tolerance {limit:g})")

    def absolute(label: str, a: float, b: float, limit: float) -> None:
        if abs(b - a) > limit:
            out.append(f"{label}: {b:.8g} against {a:.8g} (change {abs(b - a):.2e}, "
                       f"tolerance {limit:g})")

    for key in ("parameters", "weights"):
        if reference[key] != candidate[key]:
            out.append(f"{key} differ: another design problem, not another solver")
    for i in range(2):
        rel(f"vertex_bound[{i}]", rv["vertex_bound"][i], cv["vertex_bound"][i], tol.level)
        rel(f"vertex_hinf[{i}]", rv["vertex_hinf"][i], cv["vertex_hinf"][i], tol.vertex_hinf)
    for a, b in zip(rv["level_scan"], cv["level_scan"]):
        for key in ("gamma_rho_min", "gamma_rho_max"):
            rel(f"level_scan cap {a['cap_factor']:g} {key}", a[key], b[key], tol.level)
    rel("passive_level", rv["passive_level"], cv["passive_level"], tol.passive_level)
    absolute("grid_max_ratio", rv["grid_max_ratio"], cv["grid_max_ratio"], tol.grid_ratio_abs)
    absolute("body_mode_reduction", rv["body_mode_reduction"], cv["body_mode_reduction"],
             tol.body_mode_abs)
    if rv["grid_stable"] != cv["grid_stable"]:
        out.append(f"grid_stable: {cv['grid_stable']} against {rv['grid_stable']}")
    rs, cs = (_structure_figures(x["theorem1"]["structure"]) for x in (rv, cv))
    out += [f"theorem1 structure {k}: {cs[k]} against {rs[k]}" for k in rs if rs[k] != cs[k]]
    if rv["theorem1"]["feasible"] != cv["theorem1"]["feasible"]:
        out.append(f"theorem1 feasible: {cv['theorem1']['feasible']} against "
                   f"{rv['theorem1']['feasible']}")
    return out


def bump_metrics(art: dict) -> dict[str, dict[str, float]]:
    """The paper's bump (3 cm, 30 km/h, 1 ms) in the monolithic closed loop with the gains
    of ``art``: peak zs, peak zdef, RMS zs_ddot and J (vs passive c0, healthy) per run."""
    from fmus.metrics import performance_index

    design = Design.from_dict(art)
    ref = closed_loop.metrics(closed_loop.simulate(
        design, alpha=1.0, mode="passive", passive_c=design.parameters.c0))
    out = {}
    for name, kw in BUMP_RUNS.items():
        m = closed_loop.metrics(closed_loop.simulate(design, **kw), kw["alpha"])
        out[name] = {k: float(m[k]) for k in BUMP_METRICS if k != "J"}
        out[name]["J"] = performance_index(m, ref)["J"]
    return out


def compare_bump(reference: dict, candidate: dict,
                 tol: Tolerances = DEFAULT_TOLERANCES) -> list[str]:
    """The bump metrics (:func:`bump_metrics` dicts) of ``candidate`` that differ from
    ``reference``'s by more than ``tol.bump`` (relative)."""
    out = []
    for run, ms in reference.items():
        for key, a in ms.items():
            b = candidate[run][key]
            if _rel(b, a) > tol.bump:
                out.append(f"bump {run} {key}: {b:.6g} against {a:.6g} (relative change "
                           f"{_rel(b, a):.2e}, tolerance {tol.bump:g})")
    return out
