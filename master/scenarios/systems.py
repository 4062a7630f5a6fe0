"""The scenarios of the paper's section 5 and of the project as systems of FMU instances."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fmus.core import fault
from fmus.core.road import PAPER_BUMP_LENGTH, PAPER_SPEED
from fmus.core.sensors import SPEC

from ..engine.system import Connection, Instance, System

PLANT_OUTPUTS = ("zs", "zs_dot", "zus", "zus_dot", "zs_ddot", "zus_ddot", "zdef", "zdef_dot",
                 "F_sa", "F_tire")

# Section 5 of the paper: 30 km/h, 3 cm bump on [1, 1.5] s (4.17 m long), 0 to 6 s, 1 ms.
BUMP_ROAD = {"bump_height": 0.03, "bump_start": 1.0, "bump_length": PAPER_BUMP_LENGTH,
             "speed": PAPER_SPEED}
STOP_TIME = 6.0
STEP = 1e-3


@dataclass
class Run:
    """One named run of a scenario: its system and what it is.

    ``what`` is the label's template: ``{fault}`` and ``{road}`` stand for the fault profile
    and the road in words, read from the instances' start values when asked (after any
    ``--set``). ``pinned``: instances whose values define the run (a healthy run's
    ``fault``); a ``--set`` that does not name the run leaves them alone."""

    name: str
    system: System
    what: str
    pinned: tuple[str, ...] = ()
    config: str = "paper"  # the configuration of CONFIGS the system is built in
    extra: dict = field(default_factory=dict)
    overrides: dict = field(default_factory=dict)  # the --set values applied to this run

    @property
    def label(self) -> str:
        from . import labels

        return self.what.format(fault=labels.fault_text(self.system),
                                road=labels.road_text(self.system))

    @property
    def alpha(self) -> float:
        """The true alpha of a constant fault profile, NaN if it varies."""
        from . import labels

        return labels.constant_alpha(self.system)


def _pinned(alpha: float) -> tuple[str, ...]:
    """A healthy run keeps its fault: it is the reference the leak is compared with."""
    return ("fault",) if alpha >= 1.0 else ()


def passive_system(fmu_dir: Path, alpha: float, name: str = "passive") -> System:
    """RoadProfile + QuarterCar with F_req left at 0: the soft passive damper c_min.

    Stepping order: the plant first, so that in Gauss-Seidel it reads the road at the
    start of each step (zr(t), extrapolated inside the step with zr_dot).
    """
    return passive_damper_system(fmu_dir, alpha, None, name)


def passive_runs(fmu_dir: Path, config: str = "paper") -> list[Run]:
    """The passive scenario: c_min damper with a 50 % leak and healthy (no estimator, no
    controller: the same in both configurations)."""
    check_config(config)
    return [
        Run("passive_cmin", passive_system(fmu_dir, 0.5, "passive_cmin"),
            "passive c_min, {fault}"),
        Run("passive_cmin_healthy", passive_system(fmu_dir, 1.0, "passive_cmin_healthy"),
            "passive c_min, {fault}", _pinned(1.0)),
    ]


ESTIMATOR_OUTPUTS = ("alpha_hat", "f_hat", "zs_hat", "zus_hat")
CONTROLLER_OUTPUTS = ("F_req", "u", "rho", "eps", "kappa", "zdef_hat", "zs_dot_hat",
                      "zt_hat", "zus_dot_hat")

CONFIGS = ("paper", "realistic")
# Realistic configuration: what the estimator and the controller read from the Sensors FMU
# and what the estimator records. The controller's own observer turns the same three
# measurements into its state (LpvFtcController measurements = 2).
SENSOR_CHANNELS = ("zdef", "zs_ddot", "zus_ddot")
REALISTIC_ESTIMATOR_OUTPUTS = ("alpha_hat", "f_hat", "zs_hat", "zs_dot_hat", "zus_hat",
                               "zus_dot_hat", "zdef_hat", "zdef_dot_hat", "zt_hat", "ms_hat",
                               "learning", "sensors_match", "noise_ratio")
ESTIMATOR_MODE = {"paper": 1, "realistic": 2}  # FafeEstimator parameter ``mode``
# The sensor specification is declared once per system, on the Sensors instance: the
# estimator and the controller assume the same sigma_*, q_* (fmus/core/sensors.py, SPEC).
SPEC_INSTANCE = "sensors"
SPEC_USERS = ("estimator", "controller")


def spec_ties(ref: str) -> tuple[str, ...]:
    """The start values that follow ``ref``: ``sensors.sigma_zdef`` -> ``estimator.
    sigma_zdef``, ``controller.sigma_zdef`` (the declared sensors, one value per system);
    nothing for any other variable."""
    inst, _, var = ref.partition(".")
    if inst != SPEC_INSTANCE or var not in SPEC:
        return ()
    return tuple(f"{user}.{var}" for user in SPEC_USERS)


CONTROLLER_MEASUREMENTS = {"paper": 1, "realistic": 2}  # LpvFtcController ``measurements``


def check_config(config: str) -> str:
    if config not in CONFIGS:
        raise ValueError(f"config = {config!r} is not allowed: choose one of {CONFIGS}")
    return config


def _plant_and_road(fmu_dir: Path, alpha: float) -> tuple[list[Instance], list[Connection]]:
    return ([Instance("plant", fmu_dir / "QuarterCar.fmu")],
            [Connection("road.zr", "plant.zr"), Connection("road.zr_dot", "plant.zr_dot"),
             Connection("fault.alpha", "plant.alpha")])


def _sources(fmu_dir: Path, alpha: float) -> list[Instance]:
    """The road and the fault profile (constant ``alpha``), stepped last: pure functions of
    time that the others read at the start of each step."""
    return [Instance("road", fmu_dir / "RoadProfile.fmu", dict(BUMP_ROAD)),
            Instance("fault", fmu_dir / "FaultProfile.fmu",
                     {"shape": fault.CONSTANT, "alpha0": alpha})]


def bump_system(fmu_dir: Path, alpha: float, fault_tolerant: bool, name: str,
                config: str = "paper") -> System:
    """The FMUs of the paper's signal flow (Fig. 4), in one of two configurations.

    ``paper``: the estimator (paper mode) reads the plant's noise-free zdef, zdef_dot and
    the controller the plant's true state and the road height, as in the paper.
    ``realistic``: a Sensors instance measures the plant (zdef, zs_ddot, zus_ddot with
    noise), the estimator (sensors mode) reads only the sensors and the controller's F_req,
    the controller only the sensors (through its own observer) and the estimator's
    alpha_hat: no true plant, road or fault signal reaches either.

    Gauss-Seidel order plant, (sensors,) estimator, controller, road, fault: the plant steps
    with the request computed from x(t); the sensors, estimator and controller then read
    the plant at t + h, so F_req(t + h) is computed from the state at t + h without a
    one-step delay; the road is read at the start of each step, consistent with the plant's
    zr_dot extrapolation.
    """
    check_config(config)
    fmu_dir = Path(fmu_dir)
    plant, conns = _plant_and_road(fmu_dir, alpha)
    instances = list(plant)
    if config == "realistic":
        instances.append(Instance("sensors", fmu_dir / "Sensors.fmu"))
    instances += [
        Instance("estimator", fmu_dir / "FafeEstimator.fmu",
                 {"mode": ESTIMATOR_MODE[config]} if config == "realistic" else {}),
        Instance("controller", fmu_dir / "LpvFtcController.fmu",
                 {"fault_tolerant": fault_tolerant,
                  "measurements": CONTROLLER_MEASUREMENTS[config]}),
        *_sources(fmu_dir, alpha),
    ]
    if config == "paper":
        conns += [
            Connection("plant.zdef", "estimator.zdef"),
            Connection("plant.zdef_dot", "estimator.zdef_dot"),
            Connection("controller.F_req", "estimator.F_req"),
            *(Connection(f"plant.{v}", f"controller.{v}")
              for v in ("zs", "zs_dot", "zus", "zus_dot")),
            Connection("road.zr", "controller.zr"),
            Connection("estimator.alpha_hat", "controller.alpha_hat"),
            Connection("controller.F_req", "plant.F_req"),
        ]
        estimator_outputs = ESTIMATOR_OUTPUTS
    else:
        conns += [
            *(Connection(f"plant.{c}", f"sensors.{c}") for c in SENSOR_CHANNELS),
            *(Connection(f"sensors.{c}_m", f"estimator.{c}_m") for c in SENSOR_CHANNELS),
            Connection("controller.F_req", "estimator.F_req"),
            *(Connection(f"sensors.{c}_m", f"controller.{c}_m") for c in SENSOR_CHANNELS),
            Connection("estimator.alpha_hat", "controller.alpha_hat"),
            Connection("controller.F_req", "plant.F_req"),
        ]
        estimator_outputs = REALISTIC_ESTIMATOR_OUTPUTS
    outputs = ([f"plant.{v}" for v in PLANT_OUTPUTS]
               + [f"estimator.{v}" for v in estimator_outputs]
               + [f"controller.{v}" for v in CONTROLLER_OUTPUTS])
    return System(name, instances, conns, outputs)


BASELINE_OUTPUTS = ("F_req", "Fd", "kappa", "zdef_hat", "zs_dot_hat", "zt_hat",
                    "zus_dot_hat")


def baseline_system(fmu_dir: Path, alpha: float, law: int, fault_tolerant: bool,
                    name: str) -> System:
    """The realistic bump system with the BaselineController (law ``law``, fmus/core/
    baseline_laws.py) in the LPV controller's place: the same Sensors, estimator and
    connections, so the law reads only the measurements and alpha_hat."""
    system = bump_system(fmu_dir, alpha, fault_tolerant, name, "realistic")
    ctrl = system.instance("controller")
    ctrl.fmu = Path(fmu_dir) / "BaselineController.fmu"
    ctrl.start_values = {"law": int(law), "fault_tolerant": bool(fault_tolerant)}
    system.outputs = [o for o in system.outputs if not o.startswith("controller.")] + [
        f"controller.{v}" for v in BASELINE_OUTPUTS]
    return system


def passive_damper_system(fmu_dir: Path, alpha: float, c: float | None, name: str) -> System:
    """Plant + road with a passive damper request F_req = c zdef_dot (None: F_req = 0)."""
    fmu_dir = Path(fmu_dir)
    plant, conns = _plant_and_road(fmu_dir, alpha)
    instances = list(plant)
    if c is not None:
        instances.append(Instance("controller", fmu_dir / "PassiveDamper.fmu", {"c": c}))
        conns += [Connection("plant.zdef_dot", "controller.zdef_dot"),
                  Connection("controller.F_req", "plant.F_req")]
    instances += _sources(fmu_dir, alpha)
    return System(name, instances, conns, [f"plant.{v}" for v in PLANT_OUTPUTS])


def bump_runs(fmu_dir: Path, config: str = "paper") -> list[Run]:
    """Section 5: LPV nominal vs LPV-FTC with a 50 % leak, healthy runs and passive baselines
    (the passive dampers sense nothing: the same in both configurations)."""
    from fmus.core.model import TABLE1

    check_config(config)
    runs = []
    for suffix, alpha in (("", 0.5), ("_healthy", 1.0)):
        tag = "{fault}" + (", on the sensors" if config == "realistic" else "")
        pin = _pinned(alpha)
        runs += [
            Run(f"nominal{suffix}",
                bump_system(fmu_dir, alpha, False, f"nominal{suffix}", config),
                f"LPV nominal without FTC, {tag}", pin, config),
            Run(f"ftc{suffix}", bump_system(fmu_dir, alpha, True, f"ftc{suffix}", config),
                f"LPV-FTC, {tag}", pin, config),
            Run(f"passive_c0{suffix}",
                passive_damper_system(fmu_dir, alpha, TABLE1.c0, f"passive_c0{suffix}"),
                "passive c0, {fault}", pin, config),
        ]
    runs.append(Run("passive_cmin", passive_damper_system(fmu_dir, 0.5, None, "passive_cmin"),
                    "passive c_min, {fault}", config=config))
    return runs


ROUGH_ROAD = {"profile": 2, "road_class": 4, "seed": 8608, "speed": 30.0}  # ISO 8608 class D
ROUGH_STOP, ROUGH_SWITCH = 600.0, 60.0  # [s] duration; alpha toggles 1 <-> 0.3 this often
# alpha(t): healthy for half a period, then a 70 % leak, repeating (FaultProfile shape 4).
ROUGH_FAULT = {"shape": fault.SQUARE, "alpha0": 1.0, "alpha1": 0.3, "t0": 0.0,
               "period": 2 * ROUGH_SWITCH}


def rough_runs(fmu_dir: Path, config: str = "paper") -> list[Run]:
    """Long hostile run: 600 s of ISO 8608 class D road, alpha switching 1 <-> 0.3."""
    name = "ftc_rough" + ("_realistic" if config == "realistic" else "")
    system = bump_system(fmu_dir, 1.0, True, name, config)
    system.instance("road").start_values.update(ROUGH_ROAD)
    system.instance("fault").start_values.update(ROUGH_FAULT)
    return [Run(name, system, f"LPV-FTC, {{road}}, {{fault}} ({config} configuration)",
                config=config, extra={"stop": ROUGH_STOP, "output_interval": 0.01})]


def rough_realistic_runs(fmu_dir: Path) -> list[Run]:
    """The rough run in the realistic configuration (sensors, estimator and controller on
    measurements only)."""
    return rough_runs(fmu_dir, "realistic")


def bump_realistic_runs(fmu_dir: Path) -> list[Run]:
    """Section 5's runs in the realistic configuration: Sensors (default noise), the
    estimator in sensors mode and the controller on measurements only."""
    return bump_runs(fmu_dir, "realistic")


SCENARIOS = {"passive": passive_runs, "bump": bump_runs, "bump_realistic": bump_realistic_runs,
             "rough": rough_runs, "rough_realistic": rough_realistic_runs}
