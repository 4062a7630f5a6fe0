"""Sensors FMU: what a car measures of the plant (height sensor, two accelerometers).

Its sigma_* and q_* are the sensor specification of a system (SPEC): the estimator and the
controller declare the same names, and the scenario systems set all three from one value
(master/scenarios/systems.py). ``noise_factor`` makes the parts noisier than specified.
"""

from __future__ import annotations

from ..core import sensors
from ..core.sensors import CHANNELS, SPEC, SPEC_DOC, UNITS
from .base import FtcSlave, Var

_WHAT = {"zdef": "suspension deflection (height sensor)",
         "zs_ddot": "body acceleration (MEMS accelerometer on the body)",
         "zus_ddot": "wheel acceleration (MEMS accelerometer on the wheel carrier)"}
_RANGE = {"zdef": 1.0, "zs_ddot": 1000.0, "zus_ddot": 1000.0}

VARIABLES = (
    tuple(Var(name, "parameter", *SPEC_DOC[name], min=0.0) for name in SPEC)
    + (Var("noise_factor", "parameter", "1", "Noise of the parts over the declared "
           "sigma_* (1: as declared; the estimator and the controller assume sigma_*)", 1.0,
           min=0.0),)
    + tuple(Var(f"bias_{c}", "parameter", UNITS[c], f"Constant bias of the {_WHAT[c]} (not "
                "declared: the estimator and the controller estimate it)", 0.0)
            for c in CHANNELS)
    + (Var("seed", "parameter", "", "Seed of the noise generator (deterministic per seed)",
           1, min=0, max=sensors.SEED_MAX, type="Integer"),)
    + tuple(Var(c, "input", UNITS[c], f"True {_WHAT[c].split(' (')[0]} from the plant", 0.0,
                min=-_RANGE[c], max=_RANGE[c]) for c in CHANNELS)
    + tuple(Var(f"{c}_m", "output", UNITS[c], f"Measured {_WHAT[c]}", depends=(c,))
            for c in CHANNELS)
)

class SensorsSlave(FtcSlave):
    """Noisy, biased, quantised measurements of zdef, zs_ddot and zus_ddot."""

    VARIABLES = VARIABLES
    description = ("Suspension sensors: height sensor and body and wheel accelerometers with "
                   "white noise, bias and quantisation (deterministic per seed)")

    def _configure(self) -> None:
        k = self.parameter("noise_factor")
        self.core = sensors.Sensors(
            sigma=tuple(k * self.parameter(f"sigma_{c}") for c in CHANNELS),
            bias=tuple(self.parameter(f"bias_{c}") for c in CHANNELS),
            quantum=tuple(self.parameter(f"q_{c}") for c in CHANNELS),
            seed=int(self.seed))

    def _advance(self, t: float, h: float) -> None:
        self.core.step(h)

    def compute_outputs(self) -> tuple[float, ...]:
        return self.core.measure((self.zdef, self.zs_ddot, self.zus_ddot))
