"""Sensors FMU: what a car measures of the plant (height sensor, two accelerometers)."""

from __future__ import annotations

from ..core import sensors
from ..core.sensors import CHANNELS, DEFAULT_SIGMA, UNITS
from .base import FtcSlave, Var

_WHAT = {"zdef": "suspension deflection (height sensor)",
         "zs_ddot": "body acceleration (MEMS accelerometer on the body)",
         "zus_ddot": "wheel acceleration (MEMS accelerometer on the wheel carrier)"}
_RANGE = {"zdef": 1.0, "zs_ddot": 1000.0, "zus_ddot": 1000.0}

VARIABLES = (
    tuple(Var(f"sigma_{c}", "parameter", UNITS[c], f"Noise standard deviation of the "
              f"{_WHAT[c]} per sample at 1 kHz (scaled by sqrt(1 ms / h) at a step h: "
              "constant noise density)", DEFAULT_SIGMA[c], min=0.0) for c in CHANNELS)
    + tuple(Var(f"bias_{c}", "parameter", UNITS[c], f"Constant bias of the {_WHAT[c]}", 0.0)
            for c in CHANNELS)
    + tuple(Var(f"q_{c}", "parameter", UNITS[c], f"Quantisation step of the {_WHAT[c]} "
                "(0: none)", 0.0, min=0.0) for c in CHANNELS)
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
        self.core = sensors.Sensors(
            sigma=tuple(self.parameter(f"sigma_{c}") for c in CHANNELS),
            bias=tuple(self.parameter(f"bias_{c}") for c in CHANNELS),
            quantum=tuple(self.parameter(f"q_{c}") for c in CHANNELS),
            seed=int(self.seed))

    def _advance(self, t: float, h: float) -> None:
        self.core.step(h)

    def compute_outputs(self) -> tuple[float, ...]:
        return self.core.measure((self.zdef, self.zs_ddot, self.zus_ddot))
