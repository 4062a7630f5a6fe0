"""Start-value overrides ``INSTANCE.VAR=VALUE`` for the systems of a scenario (``--set``).

A value is parsed with the type the FMU's modelDescription declares for the variable
(Real, Integer, Boolean) and checked against its declared range (Integer: also the int32
range of FMI 2.0) before anything runs; an unknown instance or variable, a variable that
takes no start value (an output, a connected input), a wrong type and a value out of range
are refused with one line naming the variable and what it allows. Parsing is strict: a
Real is a decimal number (``0_5``, ``inf``, ``nan``, ``true`` are refused), an Integer a
string of digits, a Boolean ``true`` / ``false``. Values from a TOML file arrive typed:
a TOML integer is taken for a Real, a TOML boolean never for a number.

The declared sensors are one value per system: ``sensors.sigma_zdef=...`` (any ``sigma_*``,
``q_*`` of the Sensors instance) also sets the estimator's and the controller's, unless
those are given themselves (then the sensors are not as the ECU was told).
"""

from __future__ import annotations

import fnmatch
import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path

from fmpy import read_model_description

from fmus.errors import InputError, OverrideError

from ..engine.system import System
from .systems import spec_ties

INT32 = (-(2**31), 2**31 - 1)
_REAL = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
_BOOLEAN = {"true": True, "false": False}

Value = float | int | bool


_DECLARED: dict[tuple[str, int, int], dict] = {}


def declared(fmu: Path) -> dict:
    """The ScalarVariables of an FMU by name (read once per file version)."""
    path = Path(fmu)
    try:
        st = path.stat()
    except OSError:
        raise InputError(f"{path}: no such FMU (semiactive-ftc build makes the project's; "
                         "or give the folder of yours with --fmus)") from None
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _DECLARED:
        md = read_model_description(str(path), validate=False)
        _DECLARED[key] = {v.name: v for v in md.modelVariables}
    return _DECLARED[key]


def parse_assignment(text: str) -> tuple[str, str]:
    """``"road.speed=50"`` -> ``("road.speed", "50")``."""
    ref, sep, raw = text.partition("=")
    ref, raw = ref.strip(), raw.strip()
    inst, dot, var = ref.partition(".")
    if not sep or not dot or not inst or not var or not raw:
        raise OverrideError(f"--set {text!r}: expected INSTANCE.VARIABLE=VALUE "
                            "(e.g. road.speed=50)")
    return ref, raw


def allowed(v) -> str:
    """What variable ``v`` accepts, e.g. ``a Real (km/h) in [1e-06, inf)``."""
    if v.type == "Boolean":
        return "a Boolean (true or false)"
    unit = getattr(v, "unit", None)
    unit = " (dimensionless)" if unit == "1" else f" ({unit})" if unit else ""
    return f"{'an' if v.type == 'Integer' else 'a'} {v.type}{unit} in {range_text(v)}"


def range_text(v) -> str:
    """The values a Real or Integer variable accepts, ``[1e-06, inf)``; Boolean: ``-``."""
    if v.type == "Boolean":
        return "true, false"
    lo, hi = _bounds(v)
    num = (lambda x: str(int(x))) if v.type == "Integer" else (lambda x: f"{x:g}")
    left = "(-inf" if lo == -math.inf else f"[{num(lo)}"
    right = "inf)" if hi == math.inf else f"{num(hi)}]"
    return f"{left}, {right}"


def _bounds(v) -> tuple[float, float]:
    lo = float(v.min) if v.min is not None else -math.inf
    hi = float(v.max) if v.max is not None else math.inf
    if v.type == "Integer":
        lo, hi = max(lo, INT32[0]), min(hi, INT32[1])
    return lo, hi


def coerce(ref: str, v, raw: str | Value, text: bool = True) -> Value:
    """``raw`` as a value of variable ``v``: command-line text (``text``), or a typed value
    from a spec (then a string is refused, whatever it spells)."""
    def refuse(why: str) -> OverrideError:
        return OverrideError(f"{ref}={raw!r}: {why}; {ref} is {allowed(v)}")

    if isinstance(raw, str) and not text:
        raise refuse("a string")

    if v.type == "Boolean":
        if isinstance(raw, bool):
            return raw
        if isinstance(raw, str) and raw in _BOOLEAN:
            return _BOOLEAN[raw]
        raise refuse("not a Boolean")
    if v.type == "Integer":
        if isinstance(raw, bool) or not isinstance(raw, int | str):
            raise refuse("not an Integer")
        if isinstance(raw, str):
            if not _INTEGER.fullmatch(raw):
                raise refuse("not an Integer")
            raw = int(raw)
        value: Value = int(raw)
    elif v.type == "Real":
        if isinstance(raw, bool) or not isinstance(raw, int | float | str):
            raise refuse("not a Real")
        if isinstance(raw, str) and not _REAL.fullmatch(raw):
            raise refuse("not a Real")
        value = float(raw)
        if not math.isfinite(value):
            raise refuse("not finite")
    else:
        raise OverrideError(f"{ref}: type {v.type} cannot be set")
    lo, hi = _bounds(v)
    if not lo <= value <= hi:
        raise refuse("out of range")
    return value


def _connected(system: System) -> dict[str, str]:
    return {c.dst: c.src for c in system.connections}


def resolve(assignments: Mapping[str, str | Value] | Iterable[str],
            systems: Iterable[System]) -> dict[str, Value]:
    """Check every assignment against the systems and return ``ref -> typed value``.

    ``assignments``: ``"INSTANCE.VAR=VALUE"`` strings (the command line, parsed) or a
    mapping ``ref -> typed value`` (a sweep spec). A reference must name a parameter or an
    unconnected input of an instance of at least one of ``systems``; its value must suit
    the variable of every such instance.
    """
    text = not isinstance(assignments, Mapping)
    if text:
        pairs = [parse_assignment(a) for a in assignments]
    else:
        pairs = list(assignments.items())
    systems = list(systems)
    out: dict[str, Value] = {}
    for ref, raw in pairs:
        inst_name, _, var = ref.partition(".")
        if not inst_name or not var:
            raise OverrideError(f"{ref!r}: expected INSTANCE.VARIABLE")
        found = False
        instances = {}
        for system in systems:
            for inst in system.instances:
                if inst.name != inst_name:
                    continue
                variables = declared(inst.fmu)
                instances[inst.fmu] = variables
                v = variables.get(var)
                if v is None:
                    continue
                if v.causality not in ("parameter", "input") or v.variability == "constant":
                    kind = v.causality if v.variability != "constant" else "constant"
                    raise OverrideError(f"{ref}: {'an' if kind[0] in 'aeiou' else 'a'} "
                                        f"{kind} of {Path(inst.fmu).stem}, not a parameter "
                                        "or input: it takes no start value")
                src = _connected(system).get(ref)
                if src is not None:
                    raise OverrideError(f"{ref}: this input is connected to {src} in system "
                                        f"{system.name!r}, which overwrites its start value")
                value = coerce(ref, v, raw, text)
                if found and value != out[ref]:  # same text, two declarations of it
                    raise OverrideError(f"{ref}: declared differently by two FMUs")
                out[ref], found = value, True
        if not instances:
            known = sorted({i.name for s in systems for i in s.instances})
            raise OverrideError(f"{ref}: no instance {inst_name!r}; instances: "
                                f"{', '.join(known)}")
        if not found:
            names = sorted({n for vs in instances.values() for n, v in vs.items()
                            if v.causality in ("parameter", "input")})
            raise OverrideError(f"{ref}: {inst_name} has no parameter or input {var!r}; "
                                f"its parameters and inputs: {', '.join(names)}")
    return out


def with_ties(overrides: Mapping[str, Value]) -> dict[str, Value]:
    """``overrides`` with the values that follow them: a declared sensor on the Sensors
    instance (``sensors.sigma_zdef``) is also the estimator's and the controller's
    (:func:`~master.scenarios.systems.spec_ties`), unless those are set themselves."""
    out: dict[str, Value] = {}
    for ref, value in overrides.items():
        for tied in spec_ties(ref):
            out.setdefault(tied, value)
    out.update(overrides)
    return out


def apply(system: System, overrides: Mapping[str, Value]) -> System:
    """Set the start values of ``overrides`` (already :func:`resolve` d) and of the values
    that follow them (:func:`with_ties`) on the instances of ``system`` that declare them;
    the others are left alone. Returns ``system``."""
    by_name = {i.name: i for i in system.instances}
    for ref, value in with_ties(overrides).items():
        inst_name, _, var = ref.partition(".")
        inst = by_name.get(inst_name)
        if inst is not None and var in declared(inst.fmu):
            inst.start_values[var] = value
    return system


def _declares(system: System, ref: str) -> bool:
    inst_name, _, var = ref.partition(".")
    return any(i.name == inst_name and var in declared(i.fmu) for i in system.instances)


def split_run(text: str) -> tuple[str | None, str]:
    """``"ftc_healthy:fault.alpha0=0.9"`` -> ``("ftc_healthy", "fault.alpha0=0.9")``; no
    ``RUN:`` prefix -> ``(None, text)``."""
    head, sep, rest = text.partition(":")
    if sep and "=" not in head:
        return head.strip(), rest
    return None, text


def _targets(runs: list, pattern: str | None, ref: str, text: str) -> list:
    """The runs an assignment applies to: those ``pattern`` names (a run name or a shell
    pattern), else every run that does not pin the instance."""
    if pattern is not None:
        hit = [r for r in runs if fnmatch.fnmatchcase(r.name, pattern)]
        if not hit:
            raise OverrideError(f"--set {text!r}: no run {pattern!r}; the runs: "
                                f"{', '.join(r.name for r in runs)}")
        return hit
    inst = ref.partition(".")[0]
    hit = [r for r in runs if inst not in r.pinned]
    if not hit:
        raise OverrideError(f"--set {text!r}: every run pins instance {inst!r}; name the "
                            f"runs, e.g. {runs[0].name}:{text}")
    return hit


def apply_to_runs(runs: list, assignments: Iterable[str]) -> dict[str, Value]:
    """``run SCENARIO --set [RUN:]INSTANCE.VAR=VALUE ...``: check each assignment against
    the runs it applies to and set it on them, in the order given.

    Without ``RUN:`` an assignment applies to every run whose instance declares the
    variable, except where the run pins the instance (a healthy run's ``fault``); with
    ``RUN:`` (a run name or a shell pattern, ``*_healthy``, ``*``) only to the runs it
    names, pinned or not. Each run records what it got in ``run.overrides``. Returns the
    assignments as given (``[RUN:]INSTANCE.VAR``) -> typed value."""
    runs = list(runs)
    given: dict[str, Value] = {}
    for text in assignments:
        pattern, assignment = split_run(text)
        ref, _ = parse_assignment(assignment)
        targets = _targets(runs, pattern, ref, text)
        # checked against every run, or only against the runs named
        value = resolve([assignment], [r.system for r in (runs if pattern is None
                                                          else targets)])[ref]
        for r in targets:
            if _declares(r.system, ref):
                apply(r.system, {ref: value})
                r.overrides[ref] = value
        given[f"{pattern}:{ref}" if pattern is not None else ref] = value
    return given
