"""What ``--set`` can set in a scenario: every parameter and unconnected input of every
instance of its runs, with the FMU's declared type, default, range and unit and the start
value each run gives it (``semiactive-ftc describe SCENARIO``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from . import labels
from .overrides import declared, range_text
from .systems import Run


@dataclass
class Settable:
    """One variable of one instance (and one FMU: ``controller`` is LpvFtcController in
    some runs and PassiveDamper in others)."""

    ref: str  # instance.variable
    model: str  # the FMU's model name
    type: str
    default: str
    range: str
    unit: str
    description: str
    runs: list[str] = field(default_factory=list)  # the runs where it can be set
    values: dict[str, str] = field(default_factory=dict)  # run -> its start value, if set
    pinned: list[str] = field(default_factory=list)  # runs that pin the instance


def _text(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    return f"{value:g}" if isinstance(value, float) else str(value)


def settable(runs: list[Run]) -> list[Settable]:
    """The settable variables of the runs' instances, in stepping order of the first run
    that has each instance."""
    found: dict[tuple[str, str], Settable] = {}
    for run in runs:
        connected = {c.dst for c in run.system.connections} | set(run.system.signals)
        for inst in run.system.instances:
            model = Path(inst.fmu).stem
            defaults = labels.defaults(inst.fmu)
            for name, v in declared(inst.fmu).items():
                ref = f"{inst.name}.{name}"
                if (v.causality not in ("parameter", "input") or v.variability == "constant"
                        or ref in connected):
                    continue
                key = (ref, model)
                if key not in found:
                    unit = "1" if v.unit == "1" else (v.unit or "")
                    found[key] = Settable(ref, model, v.type, _text(defaults.get(name, "")),
                                          range_text(v), unit, v.description or "")
                item = found[key]
                item.runs.append(run.name)
                if name in inst.start_values:
                    item.values[run.name] = _text(inst.start_values[name])
                if inst.name in run.pinned:
                    item.pinned.append(run.name)
    return list(found.values())


def scenario_values(item: Settable, runs: list[str]) -> str:
    """The start values the scenario's runs give a variable, grouped by value: ``0.5
    (nominal, ftc), 1 (nominal_healthy)``; ``""`` where every run keeps the default."""
    by: dict[str, list[str]] = {}
    for run in item.runs:
        by.setdefault(item.values.get(run, item.default), []).append(run)
    if list(by) == [item.default]:
        return ""
    if len(by) == 1:
        return next(iter(by))
    return ", ".join(f"{v} ({', '.join(rs) if len(rs) < len(runs) else 'every run'})"
                     for v, rs in by.items())
