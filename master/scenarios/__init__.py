"""The scenarios of the paper (section 5) and the project as systems of FMU instances."""

from .systems import (  # noqa: F401
    BUMP_ROAD,
    CONFIGS,
    CONTROLLER_OUTPUTS,
    ESTIMATOR_OUTPUTS,
    PLANT_OUTPUTS,
    REALISTIC_ESTIMATOR_OUTPUTS,
    ROUGH_FAULT,
    ROUGH_ROAD,
    ROUGH_STOP,
    ROUGH_SWITCH,
    SCENARIOS,
    STEP,
    STOP_TIME,
    Run,
    bump_runs,
    bump_system,
    passive_damper_system,
    passive_runs,
    passive_system,
    rough_runs,
)
