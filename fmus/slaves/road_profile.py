"""RoadProfile FMU: the raised-cosine bump of section 5 (or a train of them, or a pothole:
a negative height) and ISO 8608 random roads, as a signal source."""

from __future__ import annotations

from ..core import road
from .base import FtcSlave, Var

BUMP, ISO8608 = 1, 2

VARIABLES = (
    Var("profile", "parameter", "", "Road profile: 1 = raised-cosine bump (section 5), "
        "2 = ISO 8608 random road", BUMP, min=1, max=2, type="Integer"),
    Var("road_class", "parameter", "", "ISO 8608 road class 1..8 = A..H (profile 2)", 4,
        min=1, max=8, type="Integer"),
    Var("seed", "parameter", "", "Random seed of the ISO 8608 road phases (profile 2)", 1,
        min=0, type="Integer"),
    Var("bump_height", "parameter", "m", "Bump amplitude h (negative: a pothole)", 0.03,
        min=-1.0, max=1.0),
    Var("bump_start", "parameter", "s", "Time t0 at which the wheel reaches the bump",
        1.0, min=0.0),
    Var("bump_length", "parameter", "m", "Bump length along the road; the wheel is on it "
        "for T = bump_length / speed (0.5 s at 30 km/h by default)", road.PAPER_BUMP_LENGTH,
        min=1e-6),
    Var("bump_count", "parameter", "", "Number of bumps (profile 1): a train of equal bumps "
        "bump_spacing apart", 1, min=1, type="Integer"),
    Var("bump_spacing", "parameter", "m", "Distance from the start of one bump of a train to "
        "the next (>= bump_length)", 10.0, min=1e-6),
    Var("speed", "parameter", "km/h", "Vehicle speed: sets the time T on the bump and the "
        "temporal frequencies of the ISO 8608 road", road.PAPER_SPEED, min=1e-6),
    Var("zr", "output", "m", "Road height under the wheel"),
    Var("zr_dot", "output", "m/s", "Road height rate under the wheel"),
)


class RoadProfileSlave(FtcSlave):
    """Raised-cosine bump zr = h/2 (1 - cos(2 pi (t - t0) / T)) on [t0, t0 + T] (repeated
    bump_count times), or an ISO 8608 random road."""

    VARIABLES = VARIABLES
    description = ("Road profile source: raised-cosine bump (Nguyen, Sename, Dugard 2015, "
                   "sec. 5) or ISO 8608 random road")

    def _configure(self) -> None:
        problems = road.bump_problems(self.parameter("bump_height"),
                                      self.parameter("bump_start"),
                                      self.parameter("bump_length"),
                                      self.parameter("speed"), int(self.bump_count),
                                      self.parameter("bump_spacing"))
        profile, cls = int(self.profile), int(self.road_class)
        if profile not in (BUMP, ISO8608):
            problems.append(f"profile = {profile} is not allowed: must be 1 (bump) or 2 "
                            "(ISO 8608)")
        if not 1 <= cls <= 8:
            problems.append(f"road_class = {cls} is not allowed: must be in [1, 8] (A..H)")
        if int(self.seed) < 0:
            problems.append(f"seed = {int(self.seed)} is not allowed: must be >= 0")
        if problems:
            raise ValueError("; ".join(problems))
        self._duration = road.bump_duration(self.parameter("bump_length"),
                                            self.parameter("speed"))
        self._period = road.bump_duration(self.parameter("bump_spacing"),
                                          self.parameter("speed"))
        self.random = (road.Iso8608Road("ABCDEFGH"[cls - 1], self.parameter("speed"),
                                        int(self.seed)) if profile == ISO8608 else None)

    def _advance(self, t: float, h: float) -> None:
        pass  # a pure function of time: outputs are evaluated at self.time

    def compute_outputs(self) -> tuple[float, float]:
        """(zr, zr_dot) at the FMU's time."""
        if self.random is not None:
            return self.random(self.time)
        return road.bump_train(self.time, float(self.bump_height), float(self.bump_start),
                               self._duration, int(self.bump_count), self._period)
