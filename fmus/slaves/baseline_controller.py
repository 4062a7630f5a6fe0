"""BaselineController FMU: the field's semi-active laws on the sensors, with or without FTC."""

from __future__ import annotations

from dataclasses import fields

from ..core.baseline_laws import LAWS, BaselineGains, BaselineLaw, FtcLayer
from ..core.controller_ecu import ControllerEcu
from .base import FtcSlave, Var
from .lpv_ftc_controller import (
    OBSERVER_PARAMETERS,
    SCHEDULE_PARAMETERS,
    ftc_schedule,
    sensors_observer,
)
from .lpv_ftc_controller import VARIABLES as LPV_VARIABLES

_G = BaselineGains()
# Declared once with the LPV-FTC controller: its FTC layer, its observer and its sensor
# inputs are this controller's as well.
_SHARED = ("alpha_floor", "ftc_law", *SCHEDULE_PARAMETERS, *OBSERVER_PARAMETERS,
           "zdef_m", "zs_ddot_m", "zus_ddot_m", "alpha_hat")
_LPV = {v.name: v for v in LPV_VARIABLES}
_LAW_DOC = "; ".join(f"{i}: {name}" for i, name in LAWS.items())
_X_HAT = ("zdef_hat", "zs_dot_hat", "zt_hat", "zus_dot_hat")

VARIABLES = (
    Var("law", "parameter", "", f"The semi-active law ({_LAW_DOC}; "
        "docs/baselines.md)", 1, min=1, max=len(LAWS), type="Integer"),
    Var("fault_tolerant", "parameter", "", "true: the law's force goes through the LPV-FTC "
        "controller's FTC layer (compensation of alpha_hat scheduled like it); false: the law "
        "alone", False, type="Boolean"),
    Var("c_sky", "parameter", "N.s/m", "Skyhook gain (law 1)", _G.c_sky, min=0.0),
    Var("c_gnd", "parameter", "N.s/m", "Groundhook gain (law 3)", _G.c_gnd, min=0.0),
    Var("c_hyb", "parameter", "N.s/m", "Hybrid SH-GH gain (law 4)", _G.c_hyb, min=0.0),
    Var("beta", "parameter", "1", "Skyhook share of the hybrid law (law 4)", _G.beta,
        min=0.0, max=1.0),
    Var("f_mix", "parameter", "Hz", "SH-ADD crossover frequency (law 6)", _G.f_mix, min=0.0),
    Var("lq_acc", "parameter", "s4/m2", "LQ weight on zs_ddot^2 (law 7)", _G.lq_acc, min=0.0),
    Var("lq_tyre", "parameter", "1/N2", "LQ weight on the tyre force (kt zt)^2 (law 7)",
        _G.lq_tyre, min=0.0),
    Var("lq_zdef", "parameter", "1/m2", "LQ weight on zdef^2 (law 7)", _G.lq_zdef, min=0.0),
    *(_LPV[n] for n in _SHARED),
    Var("F_req", "output", "N", "Requested damper force, computed at the last sample and "
        "held (no direct feed-through): proj(Fd) in nominal mode, proj_{g^lam D}(Fd) / g "
        "with FTC"),
    Var("Fd", "output", "N", "The law's force before the damper's domain and the FTC layer"),
    _LPV["kappa"],
    *(_LPV[n] for n in _X_HAT),
)
_GAIN_NAMES = tuple(f.name for f in fields(BaselineGains))


class BaselineControllerSlave(FtcSlave):
    """Skyhook, groundhook, hybrid, ADD, SH-ADD or clipped LQ on the observer's estimate."""

    VARIABLES = VARIABLES
    VALID_STEP = (1e-4, 2e-3)  # the observer's (the LPV controller's) validated steps
    description = ("The field's semi-active laws (skyhook, groundhook, hybrid, ADD, SH-ADD, "
                   "clipped LQ) on the sensors through the LPV controller's observer, "
                   "optionally with its FTC layer")

    def _configure(self) -> None:
        p = self.design().parameters
        law_id = int(self.law)
        if law_id not in LAWS:
            raise ValueError(f"law = {law_id!r} is not allowed: must be in [1, {len(LAWS)}] "
                             f"({_LAW_DOC})")
        schedule = ftc_schedule(self)
        gains = BaselineGains(**{k: self.parameter(k) for k in _GAIN_NAMES})
        layer = FtcLayer(p, bool(self.fault_tolerant), schedule,
                         self.parameter("alpha_floor"))
        law = BaselineLaw(LAWS[law_id], p, gains, layer)
        self.core = ControllerEcu(law, p, "sensors", sensors_observer(self, p))

    def _advance(self, t: float, h: float) -> None:
        self.core.sample_sensors(h, self.zdef_m, self.zs_ddot_m, self.zus_ddot_m,
                                 self.alpha_hat)

    def compute_outputs(self) -> tuple[float, ...]:
        """Every output at once, in declaration order (F_req, Fd, kappa, x_hat)."""
        ecu = self.core
        return (*ecu.law.outputs(), ecu.law.kappa, *ecu.x_hat)
