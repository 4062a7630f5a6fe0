"""What a run really does, in words and in numbers: the road, the fault and every start
value that differs from the FMUs' defaults, read from the run's instances after every
``--set``, so that labels, figure titles and the recorded metadata follow the values used.

A default is what the FMU file's modelDescription declares (the file the run loads); where
the file does not exist yet (documentation written before a build) the FMU class's own
``Var`` declarations, from which that modelDescription is generated.
"""

from __future__ import annotations

import importlib
import math
from pathlib import Path

from fmus.core import fault

from ..engine.system import Instance, System

Value = float | int | bool
ROAD_CLASSES = "ABCDEFGH"  # ISO 8608 classes 1..8


def _parse(v) -> Value | None:
    """A modelDescription ScalarVariable's start as a typed value (None: no start)."""
    if v.start is None:
        return None
    if v.type == "Boolean":
        return str(v.start).lower() in ("true", "1")
    return int(v.start) if v.type == "Integer" else float(v.start)


def _class_defaults(model: str) -> dict[str, Value]:
    from fmus.build import SPECS

    for spec in SPECS:
        if spec.model == model:
            module = importlib.import_module(f"fmus.slaves.{spec.module}")
            cls = getattr(module, spec.cls)
            return {v.name: v.start for v in cls.VARIABLES
                    if v.causality != "output" and v.start is not None}
    return {}


def defaults(fmu: Path) -> dict[str, Value]:
    """The start values an FMU declares for its parameters and inputs."""
    fmu = Path(fmu)
    if not fmu.is_file():
        return _class_defaults(fmu.stem)
    from .overrides import declared

    return {name: value for name, v in declared(fmu).items()
            if v.causality in ("parameter", "input") and (value := _parse(v)) is not None}


def values(inst: Instance) -> dict[str, Value]:
    """The start values an instance runs with: its FMU's defaults, then its own."""
    return {**defaults(inst.fmu), **inst.start_values}


def _differs(a: Value, b: Value | None) -> bool:
    if b is None:
        return True
    if isinstance(a, bool) or isinstance(b, bool):
        return bool(a) != bool(b)
    return float(a) != float(b)


def non_defaults(system: System) -> dict[str, Value]:
    """``instance.variable -> value`` of every start value that differs from its FMU's
    default, in stepping order."""
    out: dict[str, Value] = {}
    for inst in system.instances:
        base = defaults(inst.fmu)
        for name, value in inst.start_values.items():
            if _differs(value, base.get(name)):
                out[f"{inst.name}.{name}"] = value
    return out


def _g(x: float) -> str:
    return f"{x:g}"


def road_text(system: System) -> str:
    """``3 cm bump at 30 km/h`` or ``ISO 8608 D at 30 km/h`` (the road instance's values)."""
    v = values(system.instance("road"))
    speed = f"{_g(v['speed'])} km/h"
    if int(v.get("profile", 1)) == 2:
        k = int(v["road_class"])
        name = ROAD_CLASSES[k - 1] if 1 <= k <= len(ROAD_CLASSES) else str(k)
        return f"ISO 8608 {name} at {speed}"
    return f"{_g(round(100 * v['bump_height'], 9))} cm bump at {speed}"


def fault_text(system: System) -> str:
    """The fault profile in words: ``alpha = 0.5``, ``alpha 1 -> 0.3 at 2 s``, ..."""
    v = values(system.instance("fault"))
    shape, a0, a1, t0 = int(v["shape"]), v["alpha0"], v["alpha1"], v["t0"]
    if shape == fault.CONSTANT:
        return f"alpha = {_g(a0)}"
    if shape == fault.STEP:
        return f"alpha {_g(a0)} -> {_g(a1)} at {_g(t0)} s"
    if shape == fault.RAMP:
        return f"alpha {_g(a0)} -> {_g(a1)} over [{_g(t0)}, {_g(v['t1'])}] s"
    start = f" from {_g(t0)} s" if t0 > 0 else ""
    return f"alpha {_g(a0)} <-> {_g(a1)} every {_g(v['period'] / 2)} s{start}"


def constant_alpha(system: System) -> float:
    """The true alpha of a constant fault profile; NaN if it varies in time."""
    v = values(system.instance("fault"))
    return float(v["alpha0"]) if int(v["shape"]) == fault.CONSTANT else math.nan


def fault_title(system: System) -> str:
    """A panel title: ``50 % oil leak, alpha = 0.5``, ``healthy damper, alpha = 1``."""
    alpha = constant_alpha(system)
    if math.isnan(alpha):
        return f"fault profile {fault_text(system)}"
    if alpha >= 1.0:
        return "healthy damper, alpha = 1"
    return f"{_g(round(100 * (1 - alpha), 6))} % oil leak, alpha = {_g(alpha)}"
