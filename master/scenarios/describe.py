"""The scenarios in words: each configuration's signal flow and what every scenario runs.

Read from the systems of :data:`~master.scenarios.systems.SCENARIOS` themselves (instances in
stepping order, connections, start values, recorded outputs) and from the FMU classes'
variable declarations (which outputs have direct feed-through), so docs/interfaces.md
follows the code. No FMU is built or loaded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fmus.documentation import fmt_value

from ..engine.system import Connection, System
from .systems import SCENARIOS, STEP, STOP_TIME, Run

_FMU_DIR = Path("build/fmus")  # placeholder: only the FMU file names are shown


@dataclass
class Configuration:
    """Systems with the same instances, FMUs, stepping order and connections."""

    number: int
    system: System
    runs: list[tuple[str, Run]] = field(default_factory=list)  # (scenario, run)


def _key(system: System) -> tuple:
    return (tuple((i.name, Path(i.fmu).name) for i in system.instances),
            tuple((c.src, c.dst) for c in system.connections))


def _model(system: System, instance: str) -> str:
    return Path(system.instance(instance).fmu).stem


def scenario_runs() -> dict[str, list[Run]]:
    """Every scenario's runs, in :data:`SCENARIOS` order."""
    return {name: make(_FMU_DIR) for name, make in SCENARIOS.items()}


def configurations(runs: dict[str, list[Run]]) -> list[Configuration]:
    """The distinct configurations, numbered in order of first use."""
    found: dict[tuple, Configuration] = {}
    for scenario, rs in runs.items():
        for run in rs:
            key = _key(run.system)
            if key not in found:
                found[key] = Configuration(len(found) + 1, run.system)
            found[key].runs.append((scenario, run))
    return list(found.values())


def _feedthrough(classes: dict[str, type], model: str, var: str) -> tuple[str, ...]:
    """The inputs/parameters output ``var`` of ``model`` depends on directly."""
    impl = classes.get(model)
    for v in getattr(impl, "VARIABLES", ()):
        if v.name == var:
            return v.depends
    return ()


def flow_diagram(system: System, classes: dict[str, type]) -> list[str]:
    """One line per (source instance, destination instance): the signals it carries; an
    output with direct feed-through is starred."""
    groups: dict[tuple[str, str], list[str]] = {}
    for c in system.connections:
        (si, sv), (di, dv) = Connection.split(c.src), Connection.split(c.dst)
        star = "*" if _feedthrough(classes, _model(system, si), sv) else ""
        groups.setdefault((si, di), []).append(f"{sv}{star}" if sv == dv
                                               else f"{sv}{star} -> {dv}")
    order = {i.name: k for k, i in enumerate(system.instances)}
    items = sorted(groups.items(), key=lambda kv: (order[kv[0][0]], order[kv[0][1]]))
    left = [f"{si} ({_model(system, si)})" for (si, _), _ in items]
    mid = [", ".join(sig) for _, sig in items]
    w1, w2 = max(map(len, left), default=0), max(map(len, mid), default=0)
    return [f"{a:<{w1}}  --[ {b:<{w2}} ]-->  {di} ({_model(system, di)})"
            for a, b, ((_, di), _) in zip(left, mid, items)]


def _with_unit(value: object, unit: str) -> str:
    return fmt_value(value) if unit in ("", "1") else f"{fmt_value(value)} {unit}"


def _unconnected_inputs(system: System, classes: dict[str, type]) -> list[str]:
    driven = {c.dst for c in system.connections} | set(system.signals)
    out = []
    for inst in system.instances:
        impl = classes.get(Path(inst.fmu).stem)
        for v in getattr(impl, "VARIABLES", ()):
            ref = f"{inst.name}.{v.name}"
            if v.causality == "input" and ref not in driven:
                value = inst.start_values.get(v.name, v.start)
                out.append(f"`{ref}` = {_with_unit(value, v.unit)}")
    return out


def _configuration_md(conf: Configuration, classes: dict[str, type]) -> list[str]:
    s = conf.system
    used = ", ".join(f"`{sc}/{r.name}`" for sc, r in conf.runs)
    lines = [f"### Configuration {conf.number}", "",
             f"Used by {used}.", "",
             "| instance | FMU |", "|---|---|"]
    lines += [f"| `{i.name}` | {Path(i.fmu).stem} |" for i in s.instances]
    lines += ["", "Stepping order (Gauss-Seidel, as declared): "
              + " -> ".join(f"`{i.name}`" for i in s.instances) + ".", "",
              "```text", *flow_diagram(s, classes), "```", ""]
    loose = _unconnected_inputs(s, classes)
    if loose:
        lines += ["Unconnected inputs keep their start values: " + ", ".join(loose) + ".", ""]
    connected = {c.src for c in s.connections}
    extra = [o for o in s.outputs if o not in connected]
    lines += ["Recorded in the result CSV: every connected source signal"
              + (", and " + ", ".join(f"`{o}`" for o in extra) if extra else "") + ".", ""]
    return lines


def _starts(run: Run, classes: dict[str, type]) -> dict[str, str]:
    """"instance.variable" -> "value unit" of the start values the run sets."""
    out = {}
    for inst in run.system.instances:
        units = {v.name: v.unit for v in getattr(classes.get(Path(inst.fmu).stem),
                                                   "VARIABLES", ())}
        for k, v in inst.start_values.items():
            out[f"{inst.name}.{k}"] = _with_unit(v, units.get(k, ""))
    return out


def _values(items) -> str:
    return ", ".join(f"`{k}` = {v}" for k, v in items)


def _scenario_md(name: str, runs: list[Run], numbers: dict[tuple, int],
                 classes: dict[str, type]) -> list[str]:
    doc = (SCENARIOS[name].__doc__ or "").strip().splitlines()
    starts = [_starts(r, classes) for r in runs]
    common = {k: v for k, v in starts[0].items()
              if all(s.get(k) == v for s in starts[1:])} if len(starts) > 1 else {}
    lines = [f"### `semiactive-ftc run {name}`", ""]
    if doc:
        lines += [doc[0], ""]
    if common:
        lines += [f"Set in every run: {_values(common.items())}.", ""]
    lines += ["| run | what | configuration | stop (s) | recorded | start values |",
              "|---|---|---|---|---|---|"]
    for run, st in zip(runs, starts):
        own = _values((k, v) for k, v in st.items() if k not in common)
        stop = run.extra.get("stop", STOP_TIME)
        every = run.extra.get("output_interval")
        every = f"every {fmt_value(every)} s" if every else "every step"
        lines.append(f"| `{run.name}` | {run.label} | {numbers[_key(run.system)]} | "
                     f"{fmt_value(stop)} | {every} | {own} |")
    lines.append("")
    for inst in sorted({i for r in runs for i in r.pinned}):
        names = ", ".join(f"`{r.name}`" for r in runs if inst in r.pinned)
        lines += [f"{names} keep their `{inst}` under `run {name} --set {inst}.VAR=VALUE`; "
                  f"`--set RUN:{inst}.VAR=VALUE` (a run name or pattern) sets it there.", ""]
    return lines


def markdown(classes: dict[str, type]) -> str:
    """The "Signal flow" and "Scenarios" sections of docs/interfaces.md. ``classes``: FMU
    model name -> its FMU class (for the declared direct dependencies)."""
    runs = scenario_runs()
    confs = configurations(runs)
    numbers = {_key(c.system): c.number for c in confs}
    lines = ["## Signal flow", "",
             "Each configuration is a system of FMU instances. In the diagrams an arrow "
             "carries the listed signals from an output of the left instance to the input "
             "of the same name (or the one after `->`) of the right one; `*` marks an "
             "output with direct feed-through (it depends on the source's inputs at the "
             "same instant). `semiactive-ftc order SCENARIO` derives the stepping order "
             "from these dependencies instead.", ""]
    for conf in confs:
        lines += _configuration_md(conf, classes)
    lines += ["## Scenarios", "",
              f"Every run starts at 0 s with communication step {fmt_value(STEP)} s "
              f"(`--step`) and stops at {fmt_value(STOP_TIME)} s unless the table says "
              "otherwise (`--stop`). Start values not listed are the FMUs' defaults "
              "(tables above).", ""]
    for name, rs in runs.items():
        lines += _scenario_md(name, rs, numbers, classes)
    return "\n".join(lines)
