"""QuarterCar FMU: the plant of eq. (1)-(4) with a semi-active, leaking damper."""

from __future__ import annotations

from ..core import quarter_car
from ..core.model import TABLE1, QuarterCarParameters
from .base import FtcSlave, SetHook, Var

_FORCE_INPUTS = ("F_req", "alpha")  # inputs with direct feed-through to F_sa
# Masses and stiffnesses must be > 0 (QuarterCarParameters.problems); FMI 2.0 ranges are
# closed, so the declared minimum is the smallest value taken as positive, and
# fmi2SetReal / --set refuse 0 before the first step.
POSITIVE = 1e-6

VARIABLES = (
    Var("ms", "parameter", "kg", "Sprung (body) mass, Table 1", TABLE1.ms, min=POSITIVE),
    Var("mus", "parameter", "kg", "Unsprung (wheel) mass, Table 1", TABLE1.mus,
        min=POSITIVE),
    Var("ks", "parameter", "N/m", "Suspension spring stiffness, Table 1", TABLE1.ks,
        min=POSITIVE),
    Var("kt", "parameter", "N/m", "Tyre stiffness, Table 1", TABLE1.kt, min=POSITIVE),
    Var("c_min", "parameter", "N.s/m", "Softest damper coefficient: lower edge of the "
        "dissipative domain D", TABLE1.c_min, min=0.0),
    Var("c_max", "parameter", "N.s/m", "Hardest damper coefficient: upper edge of the "
        "dissipative domain D", TABLE1.c_max, min=0.0),
    Var("max_substep", "parameter", "s", "Longest internal RK4 sub-step; the damper "
        "force is re-projected onto D at every sub-step",
        quarter_car.DEFAULT_MAX_SUBSTEP, min=1e-7, max=0.01),
    Var("zr", "input", "m", "Road height under the tyre", 0.0, min=-1.0, max=1.0),
    Var("zr_dot", "input", "m/s", "Road height rate; zr is extrapolated with it inside a "
        "step (0: zero-order hold)", 0.0, min=-100.0, max=100.0),
    Var("F_req", "input", "N", "Damper force requested by the controller (projected "
        "onto D by the damper itself)", 0.0, min=-1e6, max=1e6),
    Var("alpha", "input", "1", "Damper efficiency, eq. (3): 1 healthy, 0.5 = 50 % force "
        "lost to an oil leak", 1.0, min=0.0, max=1.0),
    Var("zs", "output", "m", "Sprung mass displacement from equilibrium"),
    Var("zs_dot", "output", "m/s", "Sprung mass velocity"),
    Var("zus", "output", "m", "Unsprung mass displacement from equilibrium"),
    Var("zus_dot", "output", "m/s", "Unsprung mass velocity"),
    Var("zs_ddot", "output", "m/s2", "Sprung mass acceleration (comfort)",
        depends=_FORCE_INPUTS),
    Var("zus_ddot", "output", "m/s2", "Unsprung mass acceleration",
        depends=_FORCE_INPUTS + ("zr", "zr_dot")),
    Var("zdef", "output", "m", "Suspension deflection zs - zus"),
    Var("zdef_dot", "output", "m/s", "Suspension deflection rate zs_dot - zus_dot"),
    Var("F_sa", "output", "N", "Force the damper actually delivers: alpha * "
        "proj_D(F_req)", depends=_FORCE_INPUTS),
    Var("F_tire", "output", "N", "Dynamic tyre force kt (zus - zr); between a step and "
        "the next road input, zr is the plant's extrapolation zr + zr_dot (t - t_k)",
        depends=("zr", "zr_dot")),
)


class QuarterCarSlave(FtcSlave):
    """Quarter car (Table 1) with a semi-active damper that may leak oil (alpha < 1)."""

    VARIABLES = VARIABLES
    description = ("Quarter-car plant (Nguyen, Sename, Dugard 2015, eq. 1-4) with a "
                   "semi-active damper whose force lies in alpha * D(zdef_dot)")
    ON_SET = SetHook(inputs=("zr", "zr_dot"), method="_road_set")  # restarts the road

    def _configure(self) -> None:
        p = QuarterCarParameters(
            ms=self.parameter("ms"), mus=self.parameter("mus"), ks=self.parameter("ks"),
            kt=self.parameter("kt"), c_min=self.parameter("c_min"),
            c_max=self.parameter("c_max"))
        self.core = quarter_car.QuarterCar(p, max_substep=self.parameter("max_substep"))

    def _road_set(self) -> None:
        """A new road sample: the road is the input again (not the extrapolation)."""
        if self.core is not None:
            self.core.road_age = 0.0

    def _advance(self, t: float, h: float) -> None:
        self.core.step(h, self.zr, self.zr_dot, self.F_req, self.alpha)

    def compute_outputs(self) -> tuple[float, ...]:
        """The outputs in declaration order, with the operations of
        :meth:`~fmus.core.quarter_car.QuarterCar.derivative` (the road extrapolated over
        its age, :meth:`~fmus.core.quarter_car.QuarterCar.road_now`)."""
        core = self.core
        p = core.p
        zs, vs, zus, vus = core.x
        v = vs - vus
        F_sa = core.damper_force(v, self.F_req, self.alpha)
        F_spring = p.ks * (zs - zus)
        F_tire = p.kt * (zus - core.road_now(self.zr, self.zr_dot))
        return (zs, vs, zus, vus, (-F_spring - F_sa) / p.ms,
                (F_spring + F_sa - F_tire) / p.mus, zs - zus, v, F_sa, F_tire)
