"""RoadProfile FMU: the raised-cosine bump of section 5 as a signal source."""

from __future__ import annotations

from ..core import road
from .base import FtcSlave, Var

VARIABLES = (
    Var("bump_height", "parameter", "m", "Bump amplitude h", 0.03, min=-1.0, max=1.0),
    Var("bump_start", "parameter", "s", "Time t0 at which the wheel reaches the bump",
        1.0, min=0.0),
    Var("bump_duration", "parameter", "s", "Time T the wheel spends on the bump", 0.5,
        min=1e-6),
    Var("speed", "parameter", "km/h", "Vehicle speed; bump length = speed * T", 30.0,
        min=1e-6),
    Var("zr", "output", "m", "Road height under the wheel"),
    Var("zr_dot", "output", "m/s", "Road height rate under the wheel"),
)


class RoadProfileSlave(FtcSlave):
    """Raised-cosine bump zr = h/2 (1 - cos(2 pi (t - t0) / T)) on [t0, t0 + T]."""

    VARIABLES = VARIABLES
    description = "Road profile source: raised-cosine bump (Nguyen, Sename, Dugard 2015, sec. 5)"

    def _configure(self) -> None:
        problems = road.bump_problems(self.parameter("bump_height"),
                                      self.parameter("bump_start"),
                                      self.parameter("bump_duration"),
                                      self.parameter("speed"))
        if problems:
            raise ValueError("; ".join(problems))

    def _advance(self, t: float, h: float) -> None:
        pass  # a pure function of time: outputs are evaluated at self.time

    def output(self, name: str) -> float:
        zr, zr_dot = road.bump(self.time, self.parameter("bump_height"),
                               self.parameter("bump_start"), self.parameter("bump_duration"))
        if name == "zr":
            return zr
        if name == "zr_dot":
            return zr_dot
        raise KeyError(name)
