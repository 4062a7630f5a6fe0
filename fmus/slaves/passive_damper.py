"""PassiveDamper FMU: the one-line baseline controller F_req = c zdef_dot."""

from __future__ import annotations

import math

from ..core.model import TABLE1
from .base import FtcSlave, Var

VARIABLES = (
    Var("c", "parameter", "N.s/m", "Damping coefficient requested from the semi-active "
        "damper (default c0 = (c_min + c_max) / 2, eq. 2)", TABLE1.c0, min=0.0),
    Var("zdef_dot", "input", "m/s", "Suspension deflection rate", 0.0, min=-100.0, max=100.0),
    Var("F_req", "output", "N", "Requested damper force c zdef_dot", depends=("zdef_dot",)),
)


class PassiveDamperSlave(FtcSlave):
    """Baseline: requests the force of a passive damper with coefficient c."""

    VARIABLES = VARIABLES
    description = "Passive-damper baseline controller: F_req = c zdef_dot"

    def _configure(self) -> None:
        c = self.parameter("c")
        if not (math.isfinite(c) and c >= 0.0):
            raise ValueError(f"c = {c!r} is not allowed: must be finite and >= 0 N.s/m")

    def _advance(self, t: float, h: float) -> None:
        pass  # static

    def compute_outputs(self) -> tuple[float]:
        return (float(self.c) * self.zdef_dot,)
