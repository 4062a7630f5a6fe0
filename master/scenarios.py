"""The scenarios of DESIGN.md as systems of FMU instances."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .system import Connection, Instance, System

PLANT_OUTPUTS = ("zs", "zs_dot", "zus", "zus_dot", "zs_ddot", "zdef", "zdef_dot",
                 "F_sa", "F_tire")

# Section 5 of the paper: 30 km/h, 3 cm bump on [1, 1.5] s, 0 to 6 s, 1 ms.
BUMP_ROAD = {"bump_height": 0.03, "bump_start": 1.0, "bump_duration": 0.5, "speed": 30.0}
STOP_TIME = 6.0
STEP = 1e-3


@dataclass
class Run:
    """One named run of a scenario: its system and the true fault alpha."""

    name: str
    system: System
    alpha: float
    label: str = ""
    extra: dict = field(default_factory=dict)


def passive_system(fmu_dir: Path, alpha: float, name: str = "passive") -> System:
    """RoadProfile + QuarterCar with F_req left at 0: the soft passive damper c_min."""
    fmu_dir = Path(fmu_dir)
    return System(
        name=name,
        # Stepping order: the plant first, so that in Gauss-Seidel it reads the road at
        # the start of each step (zr(t), extrapolated inside the step with zr_dot).
        instances=[
            Instance("plant", fmu_dir / "QuarterCar.fmu", {"alpha": alpha}),
            Instance("road", fmu_dir / "RoadProfile.fmu", dict(BUMP_ROAD)),
        ],
        connections=[Connection("road.zr", "plant.zr"),
                     Connection("road.zr_dot", "plant.zr_dot")],
        outputs=[f"plant.{v}" for v in PLANT_OUTPUTS],
    )


def passive_runs(fmu_dir: Path) -> list[Run]:
    """The passive scenario: c_min damper with a 50 % leak and healthy."""
    return [
        Run("passive_cmin", passive_system(fmu_dir, 0.5, "passive_cmin"), 0.5,
            "passive c_min, alpha = 0.5"),
        Run("passive_cmin_healthy", passive_system(fmu_dir, 1.0, "passive_cmin_healthy"), 1.0,
            "passive c_min, alpha = 1"),
    ]


SCENARIOS = {"passive": passive_runs}
