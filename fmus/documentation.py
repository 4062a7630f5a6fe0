"""What each FMU says about itself: the documentation a tool shows, from the declarations.

FMI 2.0 (section 2.3, "FMU distribution") lets an FMU carry ``model.png`` (its icon) and a
``documentation/`` folder whose entry point is ``index.html``; since FMI 2.0.4,
``documentation/externalDependencies.{txt|html}`` documents what the host must provide.
:func:`entries` builds all three for one FMU at build time, laid out like the Modelica
Association's Reference-FMUs (a page per model: what it is, its equations, a table of its
variables), from the FMU class's :class:`~fmus.slaves.variables.Var` tuple, its ``description``,
its ``VALID_STEP`` and :data:`MODELS` below (what the model is, the equations it implements
with the paper's numbers). :func:`markdown_section` renders the same facts for
docs/interfaces.md, so the page inside an FMU and the repository's interface document come
from one source.

Equation numbers are those of Nguyen, Sename, Dugard (2015), :data:`PAPER`.
"""

from __future__ import annotations

import html
import io
import shutil
import tempfile
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from .slaves.base import FtcSlave
from .slaves.variables import variability

PAPER = ("M. Q. Nguyen, O. Sename, L. Dugard, \"An LPV Fault Tolerant control for semi-active "
         "suspension - scheduled by fault estimation\", 9th IFAC Symposium on Fault Detection, "
         "Supervision and Safety for Technical Processes (SAFEPROCESS 2015), Paris, "
         "pp. 42-47, doi:10.1016/j.ifacol.2015.09.502 (HAL: hal-01226558)")
PAPER_URL = "https://doi.org/10.1016/j.ifacol.2015.09.502"

HOST_REQUIREMENTS = (
    "This FMU is a pythonfmu 0.7.0 co-simulation FMU (needsExecutionTool = true) for Linux "
    "x86_64 (binaries/linux64 only): it runs the model's Python code in a CPython 3.11 "
    "interpreter inside the host process, with numpy; every other piece of code is bundled "
    "under resources/. Its binary is a loader that uses the host's own Python if the host "
    "has one (fmpy, libcosimpy, ecospy, OMSimulator's Python package: that Python needs "
    "numpy) and otherwise loads the Python recorded when the FMU was built "
    "(binaries/linux64/python-runtime.txt: its shared libpython, home and site-packages), "
    "so C/C++ hosts (fmuCheck, fmusim, the ecos CLI, OMSimulator, ...) need no set-up on the "
    "machine that built it. Where that Python or numpy is missing, fmi2Instantiate fails "
    "with a message saying what is missing. `semiactive-ftc host-env` prints LD_PRELOAD, "
    "PYTHONHOME and PYTHONPATH for a host that wants to choose its Python instead.")


@dataclass(frozen=True)
class ModelDoc:
    """Hand-written part of an FMU's documentation: what it is and what it computes."""

    role: str  # one paragraph: what the FMU is and where it sits in the loop
    equations: tuple[tuple[str, str], ...]  # (paper reference, the equation as text)
    notes: tuple[str, ...] = ()  # deviations, numerics, how outputs are evaluated
    icon: str = "block"  # glyph of model.png (see _GLYPHS)
    color: str = "#4c72b0"


MODELS: dict[str, ModelDoc] = {
    "QuarterCar": ModelDoc(
        role="The plant: a quarter car (Table 1, Renault Megane Coupe) whose semi-active "
             "damper delivers a force inside the dissipative domain D(zdef_dot), scaled by the "
             "efficiency alpha of a damper that leaks oil.",
        equations=(
            ("eq. (1)", "ms zs'' = -F_spring - F_sa\n"
                        "mus zus'' = F_spring + F_sa - F_tire\n"
                        "F_spring = ks (zs - zus),  F_tire = kt (zus - zr)"),
            ("eq. (2), Fig. 2", "D(zdef_dot) = [c_min zdef_dot, c_max zdef_dot] (ordered), "
                                "c0 = (c_min + c_max) / 2"),
            ("eq. (3), (12)", "F_sa = alpha proj_D(zdef_dot)(F_req)   (proj: orthogonal "
                              "projection onto D)"),
            ("eq. (4)", "x = (zs, zs_dot, zus, zus_dot),  y = (zdef, zdef_dot) = "
                        "(zs - zus, zs_dot - zus_dot)"),
        ),
        notes=(
            "Integration: classic RK4 on sub-steps no longer than max_substep; the damper "
            "force is re-projected onto alpha D at every sub-step, so it stays dissipative "
            "whatever the communication step. F_req and alpha are held over a step; the road "
            "is zr + zr_dot (t - t_k) (zr_dot unconnected = 0: zero-order hold).",
            "Outputs are evaluated from the state at the communication point: zs_ddot, "
            "zus_ddot and F_sa depend directly on the inputs F_req and alpha (and zus_ddot, "
            "F_tire on zr).",
        ),
        icon="quarter_car", color="#4c72b0"),
    "RoadProfile": ModelDoc(
        role="The road under the wheel as a signal source (a pure function of time): the "
             "paper's raised-cosine bump of section 5, or an ISO 8608 random road.",
        equations=(
            ("section 5", "zr = h/2 (1 - cos(2 pi (t - t0) / T)) on [t0, t0 + T], 0 elsewhere;"
                          "  T = bump_length / (speed / 3.6)"),
            ("ISO 8608 (not in the paper)",
             "zr(t) = w(t) sum_i A_i cos(2 pi n_i v t + phi_i),  A_i = sqrt(2 Gd(n_i) dn),\n"
             "Gd(n) = Gd(n0) (n / n0)^-2, n0 = 0.1 cycle/m, 200 waves over 0.011..2.83 "
             "cycle/m,\nphases from seed, w(t) a 1 s raised-cosine fade-in"),
        ),
        notes=("zr_dot is the exact time derivative of zr; connect it to QuarterCar.zr_dot.",),
        icon="road", color="#55a868"),
    "FaultProfile": ModelDoc(
        role="The oil-leakage fault as a signal source: the damper efficiency alpha(t) of "
             "eq. (3), constant, a step, a ramp or a square wave.",
        equations=(
            ("eq. (3)", "F_sa = alpha (c0 zdef_dot + u) = c0 zdef_dot + u + f,  "
                        "f = (alpha - 1)(c0 zdef_dot + u)"),
            ("profiles", "1 constant: alpha0;  2 step: alpha0, then alpha1 from t0;\n"
                         "3 ramp: alpha0 until t0, linear to alpha1 at t1;\n"
                         "4 square wave: alpha0 before t0, then alpha0 for the first half "
                         "of every period, alpha1 for the second"),
        ),
        icon="fault", color="#c44e52"),
    "FafeEstimator": ModelDoc(
        role="The fault estimator of section 3: an adaptive observer of the damper "
             "efficiency alpha from the measured deflection y = (zdef, zdef_dot) and the "
             "commanded force F_req (the variant actually used, see the notes).",
        equations=(
            ("eq. (3)", "f = (alpha - 1) Fc,  Fc = proj_D(zdef_dot)(F_req) (the healthy-damper "
                        "force, a known regressor)"),
            ("eq. (4)", "y = C x = (zdef, zdef_dot)"),
            ("eq. (9)-(10) (shape)", "alpha_hat is corrected by a gain on the output error "
                                     "e_y = y - y_hat and its rate (proportional + integral)"),
            ("outputs", "alpha_hat in [0, 1] (projected),  f_hat = (alpha_hat - 1) Fc"),
        ),
        notes=(
            "Deviation from the paper: Theorem 1 (LMIs 7, 8, 11) cannot be satisfied with "
            "y = (zdef, zdef_dot). Implemented instead: Kalman filters of the linear "
            "time-varying model [zdef, zdef_dot, zus - zr, zus_dot, zr_dot, zr_ddot, alpha] "
            "with the regressor Fc; a detector (flat road) flags a moving road while its "
            "normalised output error exceeds z_gate, held t_hold; while flagged, the estimate "
            "comes from a smooth-road filter (road jerk intensity q_jerk) that identifies "
            "alpha during a bump.",
            "The defaults of the tuning parameters are those of the synthesis artifact "
            "bundled as resources/artifact.json.",
            "alpha_hat and the state estimates have no direct feed-through: step(t, h) "
            "corrects with y(t) and predicts to t + h with Fc held.",
        ),
        icon="estimator", color="#dd8452"),
    "LpvFtcController": ModelDoc(
        role="The LPV/H-infinity fault-tolerant controller of section 4 in road-relative "
             "coordinates x = [zdef, zs_dot, zus - zr, zus_dot]: a polytopic state feedback "
             "scheduled by rho(eps), where eps measures how far the required force lies "
             "outside the damper's domain, adapted to the estimated fault (LPV-FTC) or not "
             "(LPV nominal without FTC, fault_tolerant = false). It samples like an ECU: "
             "the request is computed in doStep and held.",
        equations=(
            ("eq. (19)", "v = K(rho) xi,  K(rho) = convex combination of the vertex gains "
                         "K(rho_min), K(rho_max)"),
            ("eq. (2)", "Fd = c_b zdef_dot + u,  c_b = 0.95 c0,  u = 200 N uf"),
            ("eq. (12)", "Fd_perp = proj of Fd onto g D,  g = max(alpha_hat, alpha_floor)^kappa "
                         "(LPV-FTC), g = 1 (nominal)"),
            ("eq. (14)", "eps = |Fd - Fd_perp|"),
            ("eq. (13)", "rho = rho_min if eps < mu;  rho_min + (rho_max - rho_min)(eps - mu)"
                         " / mu on [mu, 2 mu];  rho_max if eps > 2 mu"),
            ("request", "F_req = Fd' / g,  Fd' = Fd clamped to g^lam D (anti-windup); "
                        "kappa, lam from the excitation (ftc_law = 1) or 1 (ftc_law = 2)"),
        ),
        notes=(
            "Deviation from the paper: u is the state of a 40 Hz input filter "
            "uf' = wf (v - uf) and xi = [x; weighting-filter states; uf], so the closed loop "
            "is affine in rho and the vertex LMIs (18) certify every frozen rho. The gains "
            "come from the synthesis artifact bundled as resources/artifact.json.",
            "measurements = 1 (paper configuration): x from the plant's true zs, zs_dot, zus, "
            "zus_dot and the road's zr; measurements = 2 (realistic): x from the controller's "
            "own observer of zdef_m, zs_ddot_m, zus_ddot_m (a Kalman filter of the kinematic "
            "model, independent of the fault estimate).",
            "No output has direct feed-through: every output is computed in doStep from the "
            "inputs at that call and held until the next one.",
        ),
        icon="controller", color="#8172b3"),
    "PassiveDamper": ModelDoc(
        role="The passive baseline as a controller: it requests the force of a passive "
             "damper with coefficient c (the damper itself still clips it onto D).",
        equations=(("eq. (2)", "F_req = c zdef_dot  (default c = c0 = (c_min + c_max) / 2)"),),
        icon="damper", color="#937860"),
    "BaselineController": ModelDoc(
        role="The field's semi-active laws, the baselines of the benchmark: skyhook "
             "(continuous and on-off), groundhook, hybrid SH-GH, ADD, SH-ADD and clipped-"
             "optimal LQ, chosen by the parameter law. They read only the sensors, through "
             "the LPV controller's observer of x = [zdef, zs_dot, zus - zr, zus_dot], and "
             "optionally pass their force through the LPV-FTC controller's FTC layer with "
             "the estimator's alpha_hat. It samples like an ECU: the request is computed in "
             "doStep and held.",
        equations=(
            ("skyhook (1)", "Fd = c_sky zs_dot"),
            ("on-off (2), ADD (5)", "Fd = c_max v if zs_dot v > 0 (ADD: zs_ddot v > 0), "
                                    "else c_min v;  v = zs_dot - zus_dot"),
            ("groundhook (3), hybrid (4)", "Fd = -c_gnd zus_dot;  Fd = c_hyb (beta zs_dot - "
                                           "(1 - beta) zus_dot)"),
            ("SH-ADD (6)", "on-off on zs_dot v while zs_ddot^2 <= (2 pi f_mix)^2 zs_dot^2, on "
                           "zs_ddot v otherwise (Savaresi, Spelta 2007)"),
            ("LQ (7)", "Fd = -K x,  K the LQR gain of the road-relative model with the "
                       "damper force as input, cost lq_acc zs_ddot^2 + lq_tyre (kt zt)^2 + "
                       "lq_zdef zdef^2 + (F / 1000 N)^2"),
            ("FTC layer", "g = max(alpha_hat, alpha_floor)^kappa,  F_req = proj_{g^lam D}(Fd) "
                          "/ g  (nominal: F_req = proj_D(Fd))"),
        ),
        notes=(
            "The observer, the FTC schedule (kappa, lam) and the sensor inputs are the "
            "LpvFtcController's, declared once; the gains' defaults are tuned (docs/baselines.md"
            ").",
            "No output has direct feed-through: every output is computed in doStep from the "
            "inputs at that call and held until the next one.",
        ),
        icon="controller", color="#a05195"),
    "Sensors": ModelDoc(
        role="What a car measures of the plant: the suspension height sensor (zdef) and "
             "accelerometers on the body (zs_ddot) and the wheel carrier (zus_ddot), with "
             "white noise, bias and quantisation (not in the paper, which uses exact "
             "measurements).",
        equations=(
            ("measurement", "y = quantise(true + bias + noise),  quantise(v) = q floor(v / q "
                            "+ 1/2) (q > 0; q = 0: none)"),
            ("noise", "one Gaussian sample per communication step h, standard deviation "
                      "sigma sqrt(1 ms / h) (constant noise density), PCG64 seeded by seed"),
        ),
        icon="sensors", color="#64b5cd"),
}


# -- the facts, from the declarations --------------------------------------------------------
def start_values(impl: type[FtcSlave], resources: Sequence[Path] = ()) -> dict[str, object]:
    """The start value of every non-output variable, as the built FMU reports it: the class
    is instantiated (as pythonfmu's builder does) with its resource files beside it, so start
    values known only at instantiation (e.g. from the synthesis artifact) are the real ones."""
    with tempfile.TemporaryDirectory(prefix="sftc_doc_") as tmp:
        for res in resources:
            shutil.copy2(res, Path(tmp) / Path(res).name)
        inst = impl(instance_name="documentation", resources=tmp)
        return {v.name: getattr(inst, v.name) for v in impl.VARIABLES
                if v.causality != "output"}


def fmt_value(x: object) -> str:
    """A start value or bound as the documentation prints it."""
    if x is None:
        return ""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    return f"{float(x):.6g}"


def valid_step(impl: type) -> tuple[float, float] | None:
    """The communication-step range the FMU was validated for (class attribute
    ``VALID_STEP``), or None if it declares none."""
    rng = getattr(impl, "VALID_STEP", None)
    return None if rng is None else (float(rng[0]), float(rng[1]))


def valid_step_text(impl: type) -> str:
    rng = valid_step(impl)
    if rng is None:
        return "This FMU declares no validated communication-step range."
    return (f"Validated for communication steps from {fmt_value(rng[0])} s to "
            f"{fmt_value(rng[1])} s.")


@dataclass(frozen=True)
class Row:
    """One variable as the documentation tables show it."""

    name: str
    causality: str
    variability: str
    type: str
    start: str
    unit: str
    min: str
    max: str
    depends: str
    description: str


def rows(impl: type[FtcSlave], starts: dict[str, object]) -> list[Row]:
    """The declared variables in declaration order (= value-reference order)."""
    out = []
    for v in impl.VARIABLES:
        out.append(Row(v.name, v.causality, variability(v).name, v.type,
                       fmt_value(starts.get(v.name)), v.unit, fmt_value(v.min),
                       fmt_value(v.max), ", ".join(v.depends), v.description))
    return out


def _doc(model: str) -> ModelDoc:
    try:
        return MODELS[model]
    except KeyError:
        raise KeyError(f"FMU {model!r} has no entry in fmus.documentation.MODELS: describe "
                       "what it is and the equations it implements there") from None


# -- docs/interfaces.md --------------------------------------------------------------------
def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _bracket(r: Row) -> str:
    if not r.min and not r.max:
        return ""
    return f"[{r.min or '-inf'}, {r.max or 'inf'}]"


def markdown_section(model: str, impl: type[FtcSlave], starts: dict[str, object]) -> str:
    """The FMU's part of docs/interfaces.md."""
    d = _doc(model)
    lines = [f"### {model}", "", f"{impl.description}.", "", d.role, "",
             "| variable | causality | type | start | unit | range | depends on | "
             "description |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows(impl, starts):
        lines.append(f"| `{r.name}` | {r.causality} | {r.type} | {r.start} | {r.unit} | "
                     f"{_bracket(r)} | {r.depends} | {_md_cell(r.description)} |")
    lines += ["", "Equations:", "", "```text"]
    for ref, eq in d.equations:
        lines += [f"{ref}:", *(f"    {line}" for line in eq.splitlines())]
    lines += ["```", ""]
    lines += [*(f"- {n}" for n in d.notes), f"- {valid_step_text(impl)}", ""]
    return "\n".join(lines)


# -- documentation/index.html inside the FMU -------------------------------------------------
_CSS = """body { font-family: Helvetica, Arial, sans-serif; margin: 2em; }
div.container { max-width: 60em; margin: auto; }
h1, h2 { border-bottom: 1px solid #eaecef; padding-bottom: .3em; }
pre { background-color: #f6f8fa; border-radius: 3px; font-size: 90%; padding: 12px;
      overflow: auto; }
table { border-collapse: collapse; }
th, td { font-size: 0.9em; border: 1px solid #dfe2e5; padding: 4px 10px; text-align: left;
         vertical-align: top; }
td.num { text-align: right; }
img.icon { float: right; }"""


def index_html(model: str, impl: type[FtcSlave], starts: dict[str, object], *,
               version: str = "", guid: str = "",
               host_requirements: str = HOST_REQUIREMENTS) -> str:
    """documentation/index.html of the FMU ``model``."""
    d = _doc(model)
    e = html.escape
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           f"<title>{e(model)}</title>", f"<style>\n{_CSS}\n</style>", "</head>", "<body>",
           '<div class="container">',
           f'<img class="icon" src="../model.png" alt="{e(model)} icon" width="128" '
           'height="128">',
           f"<h1>{e(model)}</h1>", f"<p><b>{e(impl.description)}.</b></p>",
           f"<p>{e(d.role)}</p>"]
    out += ["<h2>Equations</h2>",
            f"<p>Equation numbers refer to the paper (<a href=\"{PAPER_URL}\">doi</a>).</p>",
            "<table>", "<thead><tr><th>Reference</th><th>Equation</th></tr></thead>",
            "<tbody>"]
    out += [f"<tr><td>{e(ref)}</td><td><pre>{e(eq)}</pre></td></tr>"
            for ref, eq in d.equations]
    out += ["</tbody>", "</table>"]
    if d.notes:
        out += ["<ul>", *(f"<li>{e(n)}</li>" for n in d.notes), "</ul>"]
    out += ["<h2>Variables</h2>",
            "<p>Ranges are checked: a parameter outside its range makes initialization "
            "fail, an input outside its range (or not finite) makes the next fmi2DoStep "
            "return fmi2Discard; both are logged through the FMI logger with the "
            "variable's name, value and allowed range. <i>Depends on</i>: the inputs and "
            "parameters an output depends on directly (ModelStructure).</p>",
            "<table>", "<thead><tr>"]
    heads = ("Variable", "Causality", "Variability", "Type", "Start", "Unit", "Min", "Max",
             "Depends on", "Description")
    out += [f"<th>{h}</th>" for h in heads] + ["</tr></thead>", "<tbody>"]
    for r in rows(impl, starts):
        out.append(
            f"<tr><td><code>{e(r.name)}</code></td><td>{r.causality}</td>"
            f"<td>{r.variability}</td><td>{r.type}</td><td class=\"num\">{e(r.start)}</td>"
            f"<td>{e(r.unit)}</td><td class=\"num\">{e(r.min)}</td>"
            f"<td class=\"num\">{e(r.max)}</td><td>{e(r.depends)}</td>"
            f"<td>{e(r.description)}</td></tr>")
    out += ["</tbody>", "</table>",
            "<h2>Communication step</h2>", f"<p>{e(valid_step_text(impl))}</p>",
            "<h2>Host requirements</h2>", f"<p>{e(host_requirements)}</p>",
            '<p>The same text: <a href="externalDependencies.txt">externalDependencies.txt'
            "</a>.</p>",
            "<h2>Reference</h2>", f"<p>{e(PAPER)}.</p>",
            "<p>Built by semiactive-ftc"
            + (f" {e(version)}" if version else "")
            + (f", GUID <code>{e(guid)}</code>" if guid else "")
            + f"; license {e(str(impl.license))}.</p>",
            "</div>", "</body>", "</html>", ""]
    return "\n".join(out)


# -- model.png ---------------------------------------------------------------------------------
def _glyph_quarter_car(ax) -> None:
    ax.add_patch(_rect(0.3, 0.62, 0.4, 0.16))  # body
    ax.add_patch(_rect(0.36, 0.32, 0.28, 0.12))  # wheel
    ax.plot(*_zigzag(0.42, 0.44, 0.62), color="white", lw=1.5)  # spring
    ax.plot([0.58, 0.58], [0.44, 0.51], color="white", lw=1.5)  # damper rod
    ax.plot([0.54, 0.62, 0.62, 0.54], [0.58, 0.58, 0.51, 0.51], color="white", lw=1.5)
    ax.plot([0.58, 0.58], [0.58, 0.62], color="white", lw=1.5)
    ax.plot(*_zigzag(0.5, 0.2, 0.32), color="white", lw=1.5)  # tyre
    ax.plot([0.3, 0.7], [0.2, 0.2], color="white", lw=2)


def _glyph_road(ax) -> None:
    import numpy as np

    x = np.linspace(0.15, 0.85, 80)
    y = 0.35 + 0.25 * np.where(np.abs(x - 0.5) < 0.2,
                               0.5 * (1 + np.cos(np.pi * (x - 0.5) / 0.2)), 0.0)
    ax.plot(x, y, color="white", lw=3)


def _glyph_fault(ax) -> None:
    ax.plot([0.15, 0.45, 0.45, 0.85], [0.65, 0.65, 0.4, 0.4], color="white", lw=3)
    ax.text(0.2, 0.47, "\u03b1(t)", color="white", fontsize=13)


def _glyph_sensors(ax) -> None:
    import numpy as np

    x = np.linspace(0.15, 0.85, 60)
    wiggle = 0.05 * np.sin(37.0 * x) * np.cos(91.0 * x)  # deterministic "noise"
    ax.plot(x, 0.5 + 0.15 * np.sin(9.0 * x) + wiggle, color="white", lw=2)


def _glyph_text(text: str, size: float):
    def glyph(ax) -> None:
        ax.text(0.5, 0.52, text, color="white", fontsize=size, ha="center", va="center")
    return glyph


def _glyph_damper(ax) -> None:
    ax.plot([0.5, 0.5], [0.2, 0.45], color="white", lw=2.5)
    ax.plot([0.38, 0.38, 0.62, 0.62], [0.7, 0.45, 0.45, 0.7], color="white", lw=2.5)
    ax.plot([0.42, 0.58], [0.55, 0.55], color="white", lw=2.5)
    ax.plot([0.5, 0.5], [0.55, 0.8], color="white", lw=2.5)


def _rect(x: float, y: float, w: float, h: float):
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, facecolor="none", edgecolor="white", lw=1.5)


def _zigzag(x: float, y0: float, y1: float):
    import numpy as np

    ys = np.linspace(y0, y1, 9)
    xs = x + 0.04 * np.array([0, -1, 1, -1, 1, -1, 1, -1, 0])
    return xs, ys


_GLYPHS = {
    "quarter_car": _glyph_quarter_car, "road": _glyph_road, "fault": _glyph_fault,
    "sensors": _glyph_sensors, "damper": _glyph_damper,
    "estimator": _glyph_text("\u03b1\u0302", 30), "controller": _glyph_text("K(\u03c1)", 20),
    "block": _glyph_text("FMU", 18),
}


def icon_png(model: str, size: int = 128) -> bytes:
    """model.png: a ``size`` x ``size`` icon, the model's glyph and name on its colour.
    Deterministic for a given matplotlib: no date or software tag in the PNG."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.patches import FancyBboxPatch

    d = _doc(model)
    fig = Figure(figsize=(size / 100, size / 100), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    ax.add_patch(FancyBboxPatch((0.04, 0.04), 0.92, 0.92, boxstyle="round,pad=0,"
                                "rounding_size=0.12", facecolor=d.color, edgecolor="none"))
    _GLYPHS[d.icon](ax)
    ax.text(0.5, 0.1, model, color="white", fontsize=7 if len(model) < 12 else 6,
            ha="center", va="center")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, transparent=True, metadata={"Software": None})
    return buf.getvalue()


# -- the files an FMU carries ----------------------------------------------------------------
def entries(model: str, impl: type[FtcSlave], resources: Sequence[Path] = (), *,
            version: str = "", guid: str = "",
            host_requirements: str = HOST_REQUIREMENTS) -> list[tuple[str, bytes]]:
    """(archive name, content) of model.png, documentation/index.html and
    documentation/externalDependencies.txt for the FMU ``model`` (``host_requirements``:
    what the host must provide, :data:`HOST_REQUIREMENTS` unless the FMU is portable)."""
    starts = start_values(impl, resources)
    page = index_html(model, impl, starts, version=version, guid=guid,
                      host_requirements=host_requirements)
    return [("model.png", icon_png(model)),
            ("documentation/index.html", page.encode("utf-8")),
            ("documentation/externalDependencies.txt",
             (textwrap.fill(host_requirements, 88) + "\n").encode("utf-8"))]
