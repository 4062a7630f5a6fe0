"""LpvFtcController FMU: the LPV/H-infinity fault-tolerant controller of section 4."""

from __future__ import annotations

import math

from ..core.controller_ecu import CONFIGS, ControllerEcu
from ..core.lpv_controller import (
    ALPHA_FLOOR,
    DEFAULT_MU,
    V_GUARD,
    CompensationSchedule,
    ExcitationSchedule,
    LpvController,
)
from ..core.model import TABLE1
from ..core.sensors import SPEC, SPEC_DOC, SensorSpec
from ..core.suspension_observer import (
    DEFAULT_LEAK,
    DEFAULT_Q_BIAS,
    DEFAULT_Q_ROAD,
    DEFAULT_SIGMA_BIAS,
    SuspensionObserver,
)
from .base import FtcSlave, Var

_EXC = ExcitationSchedule()  # the defaults of the shipped law
_STATE = "(measurements = 1, paper configuration: the plant's true signal)"
_SENSOR = "(measurements = 2, realistic configuration: from the Sensors FMU)"

VARIABLES = (
    Var("fault_tolerant", "parameter", "", "true: LPV-FTC (the request compensates the "
        "estimated loss alpha_hat, docs/design.md 'The FTC law'); false: LPV nominal without FTC",
        True, type="Boolean"),
    Var("measurements", "parameter", "", "1: true state (paper configuration: zs, zs_dot, "
        "zus, zus_dot and the road height zr); 2: sensors (realistic configuration: zdef_m, "
        "zs_ddot_m, zus_ddot_m through the controller's own observer)", 1, min=1, max=2,
        type="Integer"),
    Var("mu", "parameter", "N", "Dead-zone of the scheduling law rho(eps), eq. (13)",
        DEFAULT_MU, min=0.0),
    Var("rho_min", "parameter", "1", "Lower scheduling bound (controller free to act)", 0.01,
        min=0.01, max=1.0),
    Var("rho_max", "parameter", "1", "Upper scheduling bound (control input penalised)", 1.0,
        min=0.01, max=1.0),
    Var("alpha_floor", "parameter", "1", "Smallest alpha_hat the request compensates "
        "(F_req = Fd / max(alpha_hat, alpha_floor)^kappa)", ALPHA_FLOOR, min=0.0, max=1.0),
    Var("v_guard", "parameter", "m/s", "Travel guard: rebound rate (zdef_dot > 0, the "
        "suspension extending) above which the request is never softer than c_guard "
        "(docs/design.md 'The travel guard')", V_GUARD, min=0.0),
    Var("c_guard", "parameter", "N.s/m", "Travel guard: the least damping coefficient of the "
        "request while the rebound rate exceeds v_guard (0: no guard)", TABLE1.c0,
        min=0.0, max=TABLE1.c_max),
    Var("ftc_law", "parameter", "", "1: compensation scheduled on the excitation (kappa, "
        "anti-windup domain from the measured deflection rate; docs/design.md 'The FTC law'); 2: "
        "full compensation F_req = Fd / alpha_hat on the domain alpha_hat D", 1, min=1, max=2,
        type="Integer"),
    *(Var(name, "parameter", unit, doc, default, min=0.0) for name, unit, doc, default in (
        ("tau_short", "s", "Short window of the excitation features", _EXC.tau_short),
        ("tau_long", "s", "Long window of the stationarity feature", _EXC.tau_long),
        ("r0", "1", "Stationarity ratio (long / short mean square) mapped to sigma = 0",
         _EXC.r0),
        ("r1", "1", "Stationarity ratio mapped to sigma = 1 (a continuous road)", _EXC.r1),
        ("f_hp", "Hz", "Corner of the high-pass of the high-frequency feature",
         _EXC.w_hp / (2 * math.pi)),
        ("phi0", "1", "High-frequency fraction below which an event is compensated",
         _EXC.phi0),
        ("phi1", "1", "High-frequency fraction above which an isolated event is not "
         "compensated", _EXC.phi1),
        ("snr0", "1", "Short-window mean square of the deflection rate over the variance of "
         "its estimation error below which nothing is compensated", _EXC.snr0),
        ("snr1", "1", "... above which the excitation asks for compensation in full",
         _EXC.snr1),
        ("tau_release", "s", "Time constant with which the compensation comes down, only "
         "while the excitation is not above its running level", _EXC.tau_release),
        ("kurt0", "1", "Kurtosis of the deflection rate over tau_long below which the "
         "excitation is continuous (about 3 on a random road)", _EXC.kurt0),
        ("kurt1", "1", "Kurtosis above which sharp events stand out of a quiet road (no "
         "compensation while they are high-frequency)", _EXC.kurt1),
        ("phi_long0", "1", "High-frequency fraction over tau_long below which an impulsive "
         "excitation is still compensated", _EXC.phi_long0),
        ("phi_long1", "1", "High-frequency fraction over tau_long above which an impulsive "
         "excitation is not compensated", _EXC.phi_long1))),
    *(Var(name, "parameter", *SPEC_DOC[name], min=0.0) for name in SPEC),
    Var("q_road", "parameter", "m2/s", "Road-rate noise density of the observer's model",
        DEFAULT_Q_ROAD, min=0.0),
    Var("leak", "parameter", "1/s", "Leak of the observer's velocity integrators",
        DEFAULT_LEAK, min=0.0),
    Var("sigma_bias", "parameter", "m/s2", "Prior standard deviation of each "
        "accelerometer's constant bias (the observer estimates both)", DEFAULT_SIGMA_BIAS,
        min=0.0),
    Var("q_bias", "parameter", "m2/s5", "Drift density of each accelerometer bias in the "
        "observer's model (0: constant)", DEFAULT_Q_BIAS, min=0.0),
    Var("zs", "input", "m", f"Sprung mass displacement {_STATE}", 0.0, min=-1.0, max=1.0),
    Var("zs_dot", "input", "m/s", f"Sprung mass velocity {_STATE}", 0.0, min=-100.0,
        max=100.0),
    Var("zus", "input", "m", f"Unsprung mass displacement {_STATE}", 0.0, min=-1.0, max=1.0),
    Var("zus_dot", "input", "m/s", f"Unsprung mass velocity {_STATE}", 0.0, min=-100.0,
        max=100.0),
    Var("zr", "input", "m", f"Road height under the tyre {_STATE}", 0.0, min=-1.0, max=1.0),
    Var("zdef_m", "input", "m", f"Measured suspension deflection {_SENSOR}", 0.0, min=-1.0,
        max=1.0),
    Var("zs_ddot_m", "input", "m/s2", f"Measured body acceleration {_SENSOR}", 0.0,
        min=-1000.0, max=1000.0),
    Var("zus_ddot_m", "input", "m/s2", f"Measured wheel acceleration {_SENSOR}", 0.0,
        min=-1000.0, max=1000.0),
    Var("alpha_hat", "input", "1", "Estimated damper efficiency from the estimator", 1.0,
        min=0.0, max=1.0),
    Var("F_req", "output", "N", "Requested damper force, computed at the last sample and "
        "held (no direct feed-through): Fd = c_b zdef_dot + u, divided by the "
        "compensation g in FTC mode"),
    Var("u", "output", "N", "LPV state-feedback force, eq. (19), after the input filter"),
    Var("rho", "output", "1", "Scheduling parameter rho(eps), eq. (13)"),
    Var("eps", "output", "N", "Distance from the required force to the domain, eq. (14)"),
    Var("kappa", "output", "1", "Compensation exponent of the FTC law: g = "
        "max(alpha_hat, alpha_floor)^kappa (0 in nominal mode)"),
    Var("zdef_hat", "output", "m", "Suspension deflection the law used"),
    Var("zs_dot_hat", "output", "m/s", "Body velocity the law used"),
    Var("zt_hat", "output", "m", "Tyre deflection zus - zr the law used"),
    Var("zus_dot_hat", "output", "m/s", "Wheel velocity the law used"),
)

_LAW = ("F_req", "u", "rho", "eps")
_X = ("zdef_hat", "zs_dot_hat", "zt_hat", "zus_dot_hat")



# the parameters of the FTC schedule and of the observer on the sensors: declared here and
# shared by every controller on the same layer (fmus/slaves/baseline_controller.py)
SCHEDULE_PARAMETERS = ("tau_short", "tau_long", "r0", "r1", "f_hp", "phi0", "phi1", "snr0",
                       "snr1", "tau_release", "kurt0", "kurt1", "phi_long0", "phi_long1")
OBSERVER_PARAMETERS = (*SPEC, "q_road", "leak", "sigma_bias", "q_bias")


def ftc_schedule(slave: FtcSlave) -> ExcitationSchedule | CompensationSchedule:
    """The FTC schedule a slave's ``ftc_law`` and schedule parameters select."""
    law_id = int(slave.ftc_law)
    if law_id == 1:
        return ExcitationSchedule(**{k: slave.parameter(k) for k in SCHEDULE_PARAMETERS})
    if law_id == 2:
        return CompensationSchedule()
    raise ValueError(f"ftc_law = {law_id!r} is not allowed: must be 1 (scheduled on the "
                     "excitation) or 2 (full compensation)")


def sensors_observer(slave: FtcSlave, p) -> SuspensionObserver:
    """The observer on the declared sensors a slave's parameters give (eq. (1)'s kinematics,
    fmus/core/suspension_observer.py)."""
    return SuspensionObserver(p, SensorSpec(**{name: slave.parameter(name) for name in SPEC}),
                              slave.parameter("q_road"), slave.parameter("leak"),
                              slave.parameter("sigma_bias"), slave.parameter("q_bias"))

class LpvFtcControllerSlave(FtcSlave):
    """Polytopic LPV controller scheduled by rho(eps) over the fault-adapted domain."""

    VARIABLES = VARIABLES
    # Closed-loop poles designed inside |s| < 600 rad/s for a 1 ms step; convergence
    # checked from 0.1 ms to 2 ms (docs/results.md, "Co-simulation against the monolithic
    # reference").
    VALID_STEP = (1e-4, 2e-3)
    description = ("LPV/H-infinity fault-tolerant semi-active suspension controller "
                   "(Nguyen, Sename, Dugard 2015, sec. 4) in road-relative coordinates, "
                   "fed by the true state or by the sensors through its own observer")

    def _starts(self) -> dict[str, float]:
        c = self.design().controller
        return {"rho_min": c.rho_min, "rho_max": c.rho_max}

    def _configure(self) -> None:
        d = self.design()
        p = d.parameters
        m = int(self.measurements)
        if m not in CONFIGS:
            raise ValueError(f"measurements = {m!r} is not allowed: must be 1 (true state, "
                             "paper configuration) or 2 (sensors, realistic configuration)")
        config = CONFIGS[m]
        schedule = ftc_schedule(self)
        law = LpvController(
            d.controller, p, mu=self.parameter("mu"), rho_min=self.parameter("rho_min"),
            rho_max=self.parameter("rho_max"), fault_tolerant=bool(self.fault_tolerant),
            schedule=schedule, alpha_floor=self.parameter("alpha_floor"),
            v_guard=self.parameter("v_guard"), c_guard=self.parameter("c_guard"))
        observer = sensors_observer(self, p) if config == "sensors" else None
        self.core = ControllerEcu(law, p, config, observer)

    def _advance(self, t: float, h: float) -> None:
        ecu = self.core
        if ecu.config == "state":
            ecu.sample_state(h, self.zs, self.zs_dot, self.zus, self.zus_dot, self.zr,
                             self.alpha_hat)
        else:
            ecu.sample_sensors(h, self.zdef_m, self.zs_ddot_m, self.zus_ddot_m,
                               self.alpha_hat)

    def compute_outputs(self) -> tuple[float, ...]:
        """Every output at once, in declaration order (F_req, u, rho, eps, kappa, x_hat)."""
        ecu = self.core
        return (*ecu.law.outputs(), ecu.law.kappa, *ecu.x_hat)

    def output(self, name: str) -> float:
        ecu = self.core
        if name in _LAW:
            return ecu.law.outputs()[_LAW.index(name)]
        if name == "kappa":
            return ecu.law.kappa
        return ecu.x_hat[_X.index(name)]
