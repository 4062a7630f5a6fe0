"""FafeEstimator FMU: the fault estimator of section 3 (variant actually used)."""

from __future__ import annotations

from ..core.fafe import TUNING, FafeEstimator
from ..core.model import QuarterCarParameters
from .base import FtcSlave, Var

# SI unit, meaning and allowed range of every tuning key of the core (fmus.core.fafe).
_TUNING_DOC: dict[str, tuple[str, str, float | None, float | None]] = {
    "alpha0": ("1", "Initial estimate of the damper efficiency", 0.0, 1.0),
    "gamma": ("1", "Learning rate: initial (and largest) variance of the alpha estimate",
              0.0, None),
    "q_alpha": ("1/s", "Drift intensity of alpha (forgetting: how fast a fault may change)",
                0.0, None),
    "q_road": ("m2/s", "Intensity of the unknown road rate (flat-road model)", 0.0, None),
    "r_zdef": ("m", "Noise standard deviation of the zdef measurement at 1 kHz", 0.0, None),
    "r_zdef_dot": ("m/s", "Noise standard deviation of the zdef_dot measurement at 1 kHz",
                   0.0, None),
    "z_gate": ("1", "Detector threshold on the squared normalised output error: above it "
               "the road is flagged as moving (smooth-road filter in charge)", 0.0, None),
    "t_hold": ("s", "How long the road flag holds after the last detection", 0.0, None),
    "q_jerk": ("m2/s5", "Road-jerk intensity of the smooth-road filter used while the road "
               "is flagged: low makes a smooth bump cheap and wheel-hop road content "
               "expensive, so alpha is identified during the bump", 0.0, None),
}
# p_state0 (initial state spread, in m and m/s at once) stays a design constant.
_TUNING = tuple(k for k in TUNING if k != "p_state0")

VARIABLES = tuple(
    Var(name, "parameter", _TUNING_DOC[name][0], _TUNING_DOC[name][1], None,
        min=_TUNING_DOC[name][2], max=_TUNING_DOC[name][3])
    for name in _TUNING
) + (
    Var("zdef", "input", "m", "Measured suspension deflection zs - zus (y1)", 0.0,
        min=-1.0, max=1.0),
    Var("zdef_dot", "input", "m/s", "Measured suspension deflection rate (y2)", 0.0,
        min=-100.0, max=100.0),
    Var("F_req", "input", "N", "Damper force commanded by the controller", 0.0,
        min=-1e6, max=1e6),
    Var("f_hat", "output", "N", "Estimated fault force f = (alpha_hat - 1) Fc, eq. (3), "
        "Fc the healthy-damper force proj_D(F_req)", depends=("zdef_dot", "F_req")),
    Var("alpha_hat", "output", "1", "Estimated damper efficiency, in [0, 1]"),
    Var("zs_hat", "output", "m", "Estimated sprung mass displacement (flat road assumed)"),
    Var("zs_dot_hat", "output", "m/s", "Estimated sprung mass velocity"),
    Var("zus_hat", "output", "m", "Estimated unsprung mass displacement (flat road assumed)"),
    Var("zus_dot_hat", "output", "m/s", "Estimated unsprung mass velocity"),
)

_OUTPUTS = ("f_hat", "alpha_hat", "zs_hat", "zs_dot_hat", "zus_hat", "zus_dot_hat")


class FafeEstimatorSlave(FtcSlave):
    """Adaptive estimator of the damper efficiency from y = (zdef, zdef_dot) and F_req."""

    VARIABLES = VARIABLES
    # README "Co-simulation against the monolithic reference": within 1-2 % of the 0.1 ms
    # reference up to 2 ms; at 4 ms its smooth-road filter (poles ~200 rad/s) breaks down.
    VALID_STEP = (1e-4, 2e-3)
    description = ("FAFE fault estimator (Nguyen, Sename, Dugard 2015, sec. 3): adaptive "
                   "observer of the damper efficiency alpha from zdef, zdef_dot and F_req")

    def _starts(self) -> dict[str, float]:
        tuning = self.design()["observer"]["tuning"]
        return {name: float(tuning[name]) for name in _TUNING}

    def _configure(self) -> None:
        d = self.design()
        self.core = FafeEstimator(
            d["observer"], QuarterCarParameters(**d["parameters"]),
            **{name: self.parameter(name) for name in _TUNING})

    def _advance(self, t: float, h: float) -> None:
        self.core.step(h, self.zdef, self.zdef_dot, self.F_req)

    def output(self, name: str) -> float:
        return self.core.outputs(self.zdef, self.zdef_dot, self.F_req)[_OUTPUTS.index(name)]
