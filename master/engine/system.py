"""A co-simulation system: FMU instances, their parameters and their connections."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Instance:
    """One FMU instance: ``name`` (e.g. ``plant``), its FMU file and start values."""

    name: str
    fmu: Path
    start_values: dict[str, float | bool] = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    """Output ``src`` ("instance.variable") drives input ``dst``."""

    src: str
    dst: str

    @staticmethod
    def split(ref: str) -> tuple[str, str]:
        inst, sep, var = ref.partition(".")
        if not sep or not inst or not var:
            raise ValueError(f"connector {ref!r} is not of the form 'instance.variable'")
        return inst, var


@dataclass
class System:
    """Instances in their stepping order, connections and extra recorded outputs."""

    name: str
    instances: list[Instance]
    connections: list[Connection] = field(default_factory=list)
    outputs: list[str] = field(default_factory=list)  # extra "instance.variable" to record
    # Inputs driven by the master: "instance.variable" -> f(t), set at every
    # communication point (e.g. a fault alpha(t)); recorded like connected signals.
    signals: dict[str, Callable[[float], float]] = field(default_factory=dict)

    def instance(self, name: str) -> Instance:
        for inst in self.instances:
            if inst.name == name:
                return inst
        raise KeyError(f"system {self.name!r} has no instance {name!r}; "
                       f"instances: {[i.name for i in self.instances]}")

    def recorded(self) -> list[str]:
        """Every connected source signal, then the declared extra outputs (no repeats)."""
        seen: dict[str, None] = {}
        for c in self.connections:
            seen.setdefault(c.src, None)
        for ref in list(self.signals) + self.outputs:
            seen.setdefault(ref, None)
        return list(seen)
