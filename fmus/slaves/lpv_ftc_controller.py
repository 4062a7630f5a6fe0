"""LpvFtcController FMU: the LPV/H-infinity fault-tolerant controller of section 4."""

from __future__ import annotations

from ..core.lpv_controller import DEFAULT_MU, LpvController
from ..core.model import QuarterCarParameters
from .base import FtcSlave, Var

_SCHED = ("zdef_dot", "alpha_hat")  # direct feed-through to F_req, rho and eps

VARIABLES = (
    Var("fault_tolerant", "parameter", "", "true: LPV-FTC (domain alpha_hat * D, force "
        "request compensating the estimated loss); false: LPV nominal without FTC "
        "(domain D)", True, type="Boolean"),
    Var("mu", "parameter", "N", "Dead-zone of the scheduling law rho(eps), eq. (13)",
        DEFAULT_MU, min=0.0),
    Var("rho_min", "parameter", "1", "Lower scheduling bound (controller free to act)", 0.01,
        min=0.01, max=1.0),
    Var("rho_max", "parameter", "1", "Upper scheduling bound (control input penalised)", 1.0,
        min=0.01, max=1.0),
    Var("zs", "input", "m", "Sprung mass displacement (state feedback)", 0.0, min=-1.0, max=1.0),
    Var("zs_dot", "input", "m/s", "Sprung mass velocity", 0.0, min=-100.0, max=100.0),
    Var("zus", "input", "m", "Unsprung mass displacement", 0.0, min=-1.0, max=1.0),
    Var("zus_dot", "input", "m/s", "Unsprung mass velocity", 0.0, min=-100.0, max=100.0),
    Var("zdef_dot", "input", "m/s", "Suspension deflection rate", 0.0, min=-100.0, max=100.0),
    Var("alpha_hat", "input", "1", "Estimated damper efficiency from the estimator", 1.0,
        min=0.0, max=1.0),
    Var("F_req", "output", "N", "Requested damper force Fd = c0 zdef_dot + u (FTC: divided "
        "by the estimated efficiency)", depends=_SCHED),
    Var("u", "output", "N", "LPV state-feedback force, eq. (19), after the input filter"),
    Var("rho", "output", "1", "Scheduling parameter rho(eps), eq. (13)", depends=_SCHED),
    Var("eps", "output", "N", "Distance from the required force to the domain, eq. (14)",
        depends=_SCHED),
)

_OUTPUTS = ("F_req", "u", "rho", "eps")


class LpvFtcControllerSlave(FtcSlave):
    """Polytopic LPV state feedback scheduled by rho(eps) over the fault-adapted domain."""

    VARIABLES = VARIABLES
    # Closed-loop poles designed inside |s| < 600 rad/s for a 1 ms step; convergence
    # checked from 0.1 ms to 2 ms (README, "Co-simulation against the monolithic reference").
    VALID_STEP = (1e-4, 2e-3)
    description = ("LPV/H-infinity fault-tolerant semi-active suspension controller "
                   "(Nguyen, Sename, Dugard 2015, sec. 4), scheduled by rho(eps)")

    def _starts(self) -> dict[str, float]:
        c = self.design()["controller"]
        return {"rho_min": float(c["rho_min"]), "rho_max": float(c["rho_max"])}

    def _configure(self) -> None:
        d = self.design()
        self.core = LpvController(
            d["controller"], QuarterCarParameters(**d["parameters"]),
            mu=self.parameter("mu"), rho_min=self.parameter("rho_min"),
            rho_max=self.parameter("rho_max"), fault_tolerant=bool(self.fault_tolerant))

    def _state(self) -> tuple[float, float, float, float]:
        return (self.zs, self.zs_dot, self.zus, self.zus_dot)

    def _advance(self, t: float, h: float) -> None:
        self.core.step(h, self._state(), self.zdef_dot, self.alpha_hat)

    def output(self, name: str) -> float:
        return self.core.outputs(self._state(), self.zdef_dot,
                                 self.alpha_hat)[_OUTPUTS.index(name)]
