"""The controller modes a sweep point is run in, as systems of the bump scenario family.

* ``ftc``: LPV-FTC, the controller scheduled by the estimator's alpha_hat;
* ``nominal``: "LPV nominal without FTC" (the controller ignores the fault);
* ``oracle-ftc``: the FTC controller fed the true alpha (``fault.alpha``) instead of
  alpha_hat; the estimator still runs in the loop, so its tracking is still recorded;
* ``passive-c0``: the PassiveDamper FMU with c = c0 (no estimator, no controller law);
* ``passive-cmin``: F_req = 0, the soft damper c_min;
* a baseline law (``skyhook``, ``skyhook-onoff``, ``groundhook``, ``hybrid``, ``add``,
  ``sh-add``, ``lq``: the BaselineController FMU) and the same law with the LPV-FTC
  controller's FTC layer (``skyhook-ftc``, ...): realistic configuration only (the laws
  read the sensors through the observer, never the true state).

``config`` is the system configuration of :func:`~master.scenarios.systems.bump_system`
(``"paper"``: the controller and estimator read the plant directly). Any other value is
passed on to ``bump_system(..., config=...)``, so a configuration added there (e.g. the
realistic sensors) is available here unchanged. The passive modes are mechanical dampers
with no sensor: they are the same in every configuration.
"""

from __future__ import annotations

import inspect
from pathlib import Path

from fmus.core.baseline_laws import LAWS
from fmus.errors import ModeError

from ..engine.system import Connection, System
from . import systems

BASELINE_MODES = {name + suffix: (law, suffix == "-ftc") for law, name in LAWS.items()
                  for suffix in ("", "-ftc")}
MODES = ("ftc", "nominal", "oracle-ftc", "passive-c0", "passive-cmin", *BASELINE_MODES)
PAPER = "paper"
REALISTIC = "realistic"


def modes_of(config: str) -> tuple[str, ...]:
    """The modes a configuration can build (the baseline laws run on the sensors only)."""
    return MODES if config == REALISTIC else tuple(m for m in MODES
                                                    if m not in BASELINE_MODES)


def _bump(fmu_dir: Path, fault_tolerant: bool, name: str, config: str) -> System:
    if config == PAPER:
        return systems.bump_system(fmu_dir, 1.0, fault_tolerant, name)
    if "config" not in inspect.signature(systems.bump_system).parameters:
        raise ModeError(f"config {config!r} is not available: bump_system() in "
                        "master/scenarios/systems.py knows only the 'paper' configuration")
    try:
        return systems.bump_system(fmu_dir, 1.0, fault_tolerant, name, config=config)
    except (ValueError, KeyError) as e:
        raise ModeError(f"config {config!r}: {e}") from None


def oracle(system: System) -> System:
    """Feed the controller the true fault ``fault.alpha`` instead of the estimate."""
    dst = "controller.alpha_hat"
    if not any(c.dst == dst for c in system.connections):
        raise ModeError(f"system {system.name!r} has no input {dst} to feed the true alpha")
    system.connections = [Connection("fault.alpha", dst) if c.dst == dst else c
                          for c in system.connections]
    return system


def mode_system(mode: str, fmu_dir: Path, config: str = PAPER, name: str | None = None
                ) -> System:
    """The system of one mode, healthy (alpha = 1) until overrides set the fault."""
    fmu_dir = Path(fmu_dir)
    name = name or mode
    if mode == "ftc":
        return _bump(fmu_dir, True, name, config)
    if mode == "nominal":
        return _bump(fmu_dir, False, name, config)
    if mode == "oracle-ftc":
        return oracle(_bump(fmu_dir, True, name, config))
    if mode in ("passive-c0", "passive-cmin"):
        from fmus.core.model import TABLE1

        c = TABLE1.c0 if mode == "passive-c0" else None
        return systems.passive_damper_system(fmu_dir, 1.0, c, name)
    if mode in BASELINE_MODES:
        if config != REALISTIC:
            raise ModeError(f"mode {mode!r} runs on the sensors only: config must be "
                            f"{REALISTIC!r}, not {config!r}")
        law, ftc = BASELINE_MODES[mode]
        return systems.baseline_system(fmu_dir, 1.0, law, ftc, name)
    raise ModeError(f"mode {mode!r} is not known; modes: {', '.join(MODES)}")


# Base scenarios of a sweep: start values every point starts from, and the stop time.
BASES: dict[str, tuple[dict[str, float | int], float]] = {
    "bump": ({}, systems.STOP_TIME),
    "rough": ({**{f"road.{k}": v for k, v in systems.ROUGH_ROAD.items()},
               **{f"fault.{k}": v for k, v in systems.ROUGH_FAULT.items()}},
              systems.ROUGH_STOP),
}
