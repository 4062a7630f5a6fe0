"""FaultProfile FMU: the damper efficiency alpha(t) as a signal source (eq. 3)."""

from __future__ import annotations

from ..core import fault
from .base import FtcSlave, Var

VARIABLES = (
    Var("shape", "parameter", "", "Profile: 1 = constant alpha0, 2 = step alpha0 -> alpha1 "
        "at t0, 3 = ramp alpha0 -> alpha1 over [t0, t1], 4 = square wave (from t0, alpha0 "
        "for the first half of each period, alpha1 for the second)", fault.CONSTANT,
        min=1, max=4, type="Integer"),
    Var("alpha0", "parameter", "1", "Damper efficiency before t0 (the constant value of "
        "shape 1)", 1.0, min=0.0, max=1.0),
    Var("alpha1", "parameter", "1", "Damper efficiency after the step or ramp, or the low "
        "half of the square wave", 0.5, min=0.0, max=1.0),
    Var("t0", "parameter", "s", "Time of the step, start of the ramp or of the square wave",
        0.0, min=0.0),
    Var("t1", "parameter", "s", "End of the ramp (shape 3)", 1.0, min=0.0),
    Var("period", "parameter", "s", "Period of the square wave (shape 4)", 120.0, min=0.0),
    Var("alpha", "output", "1", "Damper efficiency alpha(t), eq. (3): 1 healthy, 0.5 = 50 % "
        "force lost to an oil leak"),
)


class FaultProfileSlave(FtcSlave):
    """alpha(t): constant, step, ramp or square wave."""

    VARIABLES = VARIABLES
    description = ("Oil-leakage fault profile: damper efficiency alpha(t) as a constant, "
                   "step, ramp or square wave (Nguyen, Sename, Dugard 2015, eq. 3)")

    def _args(self) -> tuple:
        return (int(self.shape), self.parameter("alpha0"), self.parameter("alpha1"),
                self.parameter("t0"), self.parameter("t1"), self.parameter("period"))

    def _configure(self) -> None:
        problems = fault.profile_problems(*self._args())
        if problems:
            raise ValueError("; ".join(problems))
        self._profile = self._args()

    def _advance(self, t: float, h: float) -> None:
        pass  # a pure function of time: the output is evaluated at self.time

    def compute_outputs(self) -> tuple[float]:
        return (fault.alpha_at(self.time, *self._profile),)
