"""Which figures each scenario draws."""

from __future__ import annotations

from pathlib import Path

from .plots import plot_signals
from .results import Result
from .scenarios import Run


def scenario_figures(scenario: str, done: list[tuple[Run, Result]], out: Path) -> list[Path]:
    runs = [(r.label or r.name, res) for r, res in done]
    if scenario == "passive":
        return [plot_signals(
            runs,
            [("plant.zs", "zs (m)"), ("plant.zus", "zus (m)"), ("plant.zdef", "zdef (m)")],
            out / "passive.png", "Passive c_min damper over the 3 cm bump at 30 km/h")]
    raise KeyError(f"no figures defined for scenario {scenario!r}")
