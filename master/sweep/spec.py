"""A sweep specification (TOML, read with the standard library's ``tomllib``).

::

    [sweep]
    name = "smoke"
    scenario = "bump"            # base scenario: "bump" (stop 6 s) or "rough" (ISO D, 600 s)
    step = 0.001                 # communication step [s]
    stop = 2.0                   # default stop time [s] (else the base scenario's)
    modes = ["ftc", "nominal", "oracle-ftc", "passive-c0", "passive-cmin"]
    config = "paper"             # default system configuration of bump_system
    sample = { random = 20, seed = 1 }   # optional: a seeded random sample of the points

    [set]                        # start values of every point
    "road.bump_start" = 0.5

    [axes.speed]                 # a value axis: each value sets the listed targets
    set = "road.speed"           # or a list of targets
    values = [30, 60]            # or range = [20, 90, 10] (inclusive), or seeds = 2 (1, 2)

    [axes.road.levels]           # a level axis: named levels, each a table of settings
    "bump 3 cm" = { "road.profile" = 1, "road.bump_height" = 0.03 }
    "ISO A" = { "road.profile" = 2, "road.road_class" = 1, stop = 20.0 }

    [[blocks]]                   # optional: the points are the union of the blocks' grids
    name = "bumps"
    road = ["bump 3 cm"]         # level axes: the levels to take; value axes: the values
    seed = []                    # not an axis of this block
    # axes a block does not name take all their levels; a block may set modes and stop

    [report]                     # summary.md and figures
    group = ["config", "road"]   # one heatmap set per combination of these axes
    x = "speed"                  # the two main axes of the heatmaps (the other axes are
    y = "fault"                  # averaged over)
    metrics = ["rms_zs_ddot", "peak_zdef"]

Targets are ``INSTANCE.VARIABLE`` start values (checked against the FMUs like ``--set``)
or one of the point settings ``config`` (the system configuration) and ``stop`` (s).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import random
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from fmus.errors import SpecError
from fmus.metrics import metric_names

from ..scenarios.modes import BASES, MODES, PAPER

SETTINGS = ("config", "stop")  # level keys that are point settings, not start values
MAX_POINTS = 1_000_000  # points a spec may make (each a row per mode; all are enumerated)
# columns of the results table that an axis may not be named after
RESERVED = ("point", "block", "config", "mode", "stop", "step", "params", "wall_time",
            "status", "key", "spec", "fmu_digest", "metrics_digest", "environment")
Label = float | int | str


@dataclass(frozen=True)
class Axis:
    name: str
    levels: dict  # label -> {target: value}
    numeric: bool  # labels are the values of a value axis


@dataclass(frozen=True)
class Block:
    name: str
    select: dict  # axis -> list of labels (empty: not an axis of this block)
    modes: tuple[str, ...] | None = None
    stop: float | None = None


@dataclass(frozen=True)
class Report:
    group: tuple[str, ...] = ()
    x: str | None = None
    y: str | None = None
    metrics: tuple[str, ...] = ("rms_zs_ddot", "peak_zs", "peak_zdef")


@dataclass
class Point:
    """One point of the sweep: its axis labels and the settings they make."""

    index: int
    block: str
    labels: dict  # axis -> label, None where the axis is not in the point's block
    config: str
    stop: float
    modes: tuple[str, ...]
    params: dict = field(default_factory=dict)  # "instance.variable" -> value (from TOML)

    def describe(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.labels.items() if v is not None)


@dataclass
class Spec:
    path: Path
    name: str
    scenario: str
    step: float
    stop: float
    modes: tuple[str, ...]
    config: str
    base: dict
    axes: dict  # name -> Axis, in file order
    blocks: list
    sample: tuple[int, int] | None
    report: Report


def _err(path: Path, where: str, why: str) -> SpecError:
    return SpecError(f"{path}: {where}: {why}")


def _keys(path: Path, where: str, table: dict, allowed: set[str]) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise _err(path, where, f"unknown key(s) {', '.join(extra)}; allowed: "
                   f"{', '.join(sorted(allowed))}")


def _number(path: Path, where: str, x, positive: bool = True) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x) \
            or (positive and x <= 0):
        raise _err(path, where, f"{x!r} is not a {'positive ' if positive else ''}number")
    return float(x)


def _target(path: Path, where: str, ref) -> str:
    if not isinstance(ref, str) or (ref not in SETTINGS and "." not in ref):
        raise _err(path, where, f"target {ref!r} is neither INSTANCE.VARIABLE nor one of "
                   f"{', '.join(SETTINGS)}")
    return ref


def _settings(path: Path, where: str, table) -> dict:
    if not isinstance(table, dict):
        raise _err(path, where, "expected a table of TARGET = VALUE")
    for ref, value in table.items():
        _target(path, where, ref)
        if ref == "config" and not isinstance(value, str):
            raise _err(path, where, f"config {value!r} is not a string")
        if ref == "stop":
            _number(path, f"{where}.stop", value)
        if isinstance(value, dict | list):
            raise _err(path, f"{where}.{ref}", "expected a single value")
    return dict(table)


def _values(path: Path, where: str, t: dict) -> list:
    kinds = [k for k in ("values", "range", "seeds") if k in t]
    if len(kinds) != 1:
        raise _err(path, where, "give exactly one of values, range, seeds")
    kind = kinds[0]
    if kind == "values":
        vals = t["values"]
        if not isinstance(vals, list) or not vals:
            raise _err(path, f"{where}.values", "expected a non-empty list")
    elif kind == "range":
        r = t["range"]
        if not (isinstance(r, list) and len(r) == 3):
            raise _err(path, f"{where}.range", "expected [from, to, step]")
        lo, hi = (_number(path, f"{where}.range", x, False) for x in r[:2])
        step = _number(path, f"{where}.range", r[2])
        n = math.floor((hi - lo) / step + 1e-9)
        if n < 0:
            raise _err(path, f"{where}.range", "to is below from")
        ints = all(isinstance(x, int) and not isinstance(x, bool) for x in r)
        vals = [lo + k * step for k in range(n + 1)]
        vals = [int(round(v)) for v in vals] if ints else [round(v, 12) for v in vals]
    else:
        n = t["seeds"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise _err(path, f"{where}.seeds", f"{n!r} is not a positive integer")
        vals = list(range(1, n + 1))
    if len(set(map(repr, vals))) != len(vals):
        raise _err(path, where, "repeated values")
    for v in vals:
        if isinstance(v, dict | list):
            raise _err(path, where, f"{v!r} is not a single value")
    return vals


def _axis(path: Path, name: str, t) -> Axis:
    where = f"axes.{name}"
    if not isinstance(t, dict):
        raise _err(path, where, "expected a table")
    if "levels" in t:
        _keys(path, where, t, {"levels"})
        if not isinstance(t["levels"], dict) or not t["levels"]:
            raise _err(path, f"{where}.levels", "expected a non-empty table of levels")
        levels = {label: _settings(path, f"{where}.levels.{label}", s)
                  for label, s in t["levels"].items()}
        return Axis(name, levels, False)
    _keys(path, where, t, {"set", "values", "range", "seeds"})
    if "set" not in t:
        raise _err(path, where, "a value axis needs set = TARGET (or a list of targets)")
    targets = t["set"] if isinstance(t["set"], list) else [t["set"]]
    if not targets:
        raise _err(path, f"{where}.set", "no target")
    targets = [_target(path, f"{where}.set", r) for r in targets]
    vals = _values(path, where, t)
    levels = {}
    for v in vals:
        levels[v] = _settings(path, f"{where} = {v!r}", {r: v for r in targets})
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals)
    return Axis(name, levels, numeric)


def _modes(path: Path, where: str, modes) -> tuple[str, ...]:
    if not isinstance(modes, list) or not modes:
        raise _err(path, where, "expected a non-empty list of modes")
    for m in modes:
        if m not in MODES:
            raise _err(path, where, f"mode {m!r} is not known; modes: {', '.join(MODES)}")
    return tuple(modes)


def _block(path: Path, i: int, t, axes: dict) -> Block:
    where = f"blocks[{i}]"
    if not isinstance(t, dict):
        raise _err(path, where, "expected a table")
    _keys(path, where, t, {"name", "modes", "stop"} | set(axes))
    select = {}
    for name, axis in axes.items():
        if name not in t:
            select[name] = list(axis.levels)
            continue
        chosen = t[name]
        if not isinstance(chosen, list):
            raise _err(path, f"{where}.{name}", "expected a list")
        if not axis.numeric:
            for label in chosen:
                if label not in axis.levels:
                    raise _err(path, f"{where}.{name}", f"{label!r} is not a level of axis "
                               f"{name}; levels: {', '.join(map(str, axis.levels))}")
        else:
            for v in chosen:
                _number(path, f"{where}.{name}", v, False)
        select[name] = list(chosen)
    return Block(str(t.get("name", f"block {i + 1}")),
                 select,
                 _modes(path, f"{where}.modes", t["modes"]) if "modes" in t else None,
                 _number(path, f"{where}.stop", t["stop"]) if "stop" in t else None)


def _report(path: Path, t, axes: dict) -> Report:
    if not isinstance(t, dict):
        raise _err(path, "report", "expected a table")
    _keys(path, "report", t, {"group", "x", "y", "metrics"})
    names = list(axes)
    group = tuple(t.get("group", ()))
    x = t.get("x", next((n for n in names if n not in group), None))
    y = t.get("y", next((n for n in names if n not in group and n != x), None))
    for where, name in [("group", g) for g in group] + [("x", x), ("y", y)]:
        if name is not None and name not in axes:
            raise _err(path, f"report.{where}", f"{name!r} is not an axis; axes: "
                       f"{', '.join(names)}")
    metrics = tuple(t.get("metrics", Report.metrics))
    return Report(group, x, y, metrics)


def load(path: Path) -> Spec:
    """Read and check a spec (structure only: start values are checked against the FMUs
    when the runs are planned)."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as e:
        raise SpecError(f"{path}: cannot read: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not valid TOML: {e}") from None
    _keys(path, "top level", doc, {"sweep", "set", "axes", "blocks", "report"})
    sw = doc.get("sweep", {})
    _keys(path, "sweep", sw, {"name", "scenario", "step", "stop", "modes", "config", "sample"})
    scenario = sw.get("scenario", "bump")
    if scenario not in BASES:
        raise _err(path, "sweep.scenario", f"{scenario!r} is not a base scenario; choose "
                   f"{', '.join(BASES)}")
    base_params, base_stop = BASES[scenario]
    step = _number(path, "sweep.step", sw.get("step", 1e-3))
    stop = _number(path, "sweep.stop", sw.get("stop", base_stop))
    modes = _modes(path, "sweep.modes", sw.get("modes", list(MODES)))
    config = sw.get("config", PAPER)
    if not isinstance(config, str):
        raise _err(path, "sweep.config", f"{config!r} is not a string")
    sample = None
    if "sample" in sw:
        s = sw["sample"]
        if s != "grid":
            if not isinstance(s, dict) or set(s) - {"random", "seed"} or "random" not in s:
                raise _err(path, "sweep.sample", 'expected "grid" or { random = N, seed = S }')
            n, seed = s["random"], s.get("seed", 0)
            if isinstance(n, bool) or not isinstance(n, int) or n < 1 or \
                    isinstance(seed, bool) or not isinstance(seed, int):
                raise _err(path, "sweep.sample", "random and seed must be integers, random >= 1")
            sample = (n, seed)
    base = {**base_params, **_settings(path, "set", doc.get("set", {}))}
    for key in SETTINGS:
        if key in base:
            raise _err(path, "set", f"{key} belongs in [sweep], not in [set]")
    axes_t = doc.get("axes", {})
    if not isinstance(axes_t, dict):
        raise _err(path, "axes", "expected a table of axes")
    axes = {name: _axis(path, name, t) for name, t in axes_t.items()}
    metrics = set(metric_names())
    for name, axis in axes.items():
        shared = name == "config" and all(set(lv) == {"config"} for lv in axis.levels.values())
        if (name in RESERVED and not shared) or name in metrics:
            raise _err(path, f"axes.{name}", f"{name!r} is a column of the results table"
                       f"{' (a metric)' if name in metrics else ''}; name the axis otherwise"
                       " (an axis 'config' may only set config)")
    blocks_t = doc.get("blocks", [{"name": "all"}])
    if not isinstance(blocks_t, list) or not blocks_t:
        raise _err(path, "blocks", "expected a non-empty array of tables [[blocks]]")
    blocks = [_block(path, i, t, axes) for i, t in enumerate(blocks_t)]
    _shared_targets(path, blocks, axes)
    size = sum(math.prod(len(b.select[n]) for n in axes if b.select[n]) for b in blocks)
    if size > MAX_POINTS:
        raise _err(path, "axes", f"the blocks' grids make {size:.3g} points: at most "
                   f"{MAX_POINTS} (a sample is drawn from the whole grid); split the spec")
    report = _report(path, doc.get("report", {}), axes)
    return Spec(path, str(sw.get("name", path.stem)), scenario, step, stop, modes, config,
                base, axes, blocks, sample, report)


def digest(spec: Spec) -> str:
    """What the point numbers of ``spec`` mean: every point (before ``--only``) with its
    labels and settings, and the step. Two specs with the same digest number the same
    runs alike; the summary compares the modes of a point only within one."""
    text = json.dumps([spec.step, [[p.index, p.block, p.labels, p.config, p.stop,
                                    list(p.modes), sorted(p.params.items(), key=str)]
                                   for p in points(spec)]], default=repr, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _shared_targets(path: Path, blocks: list, axes: dict) -> None:
    """Refuse two axes of one block that set the same target: a point would take the
    value of one and carry the labels of both (a row saying 30 km/h that ran at 90)."""
    targets = {n: {t for lv in a.levels.values() for t in lv} for n, a in axes.items()}
    for block in blocks:
        active = [n for n in axes if block.select[n]]
        for i, a in enumerate(active):
            for b in active[i + 1:]:
                both = sorted(targets[a] & targets[b])
                if both:
                    raise _err(path, f"axes.{a} and axes.{b}", f"both set {both[0]} (block "
                               f"{block.name}): set each target from one axis only")


def _level(axis: Axis, label) -> dict:
    if axis.numeric:
        targets = next(iter(axis.levels.values())).keys()
        return {r: label for r in targets}
    return axis.levels[label]


def parse_only(texts: list[str], spec: Spec) -> dict[str, list]:
    """``--only AXIS=L1,L2``: restrict axes to some of their levels (labels as written in
    the spec; numbers compared as numbers)."""
    out: dict[str, list] = {}
    for text in texts:
        name, sep, rest = text.partition("=")
        if not sep or name not in spec.axes:
            raise SpecError(f"--only {text!r}: expected AXIS=LEVEL[,LEVEL...] with AXIS one "
                            f"of {', '.join(spec.axes)}")
        axis = spec.axes[name]
        known = list(dict.fromkeys([*axis.levels, *(v for b in spec.blocks
                                                    for v in b.select[name])]))
        chosen = []
        for item in rest.split(","):
            item = item.strip()
            match = [lv for lv in known if str(lv) == item or
                     (axis.numeric and _as_float(item) == lv)]
            if not match:
                raise SpecError(f"--only {text!r}: {item!r} is not a level of axis {name}; "
                                f"levels: {', '.join(map(str, known))}")
            chosen += match
        out[name] = chosen
    return out


def _as_float(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def points(spec: Spec, only: dict[str, list] | None = None) -> list[Point]:
    """Every point of the spec (blocks in order, each the grid of its axes in file order;
    repeated points dropped), or the seeded random sample of them; then those whose labels
    ``only`` allows (a point outside an axis's block is not in a subset of that axis)."""
    only = only or {}
    out: list[Point] = []
    seen: set[str] = set()
    names = list(spec.axes)
    for block in spec.blocks:
        active = [n for n in names if block.select[n]]
        for combo in itertools.product(*(block.select[n] for n in active)):
            labels = dict.fromkeys(names)
            params = dict(spec.base)
            config, stop = spec.config, block.stop or spec.stop
            for n, label in zip(active, combo):
                labels[n] = label
                for ref, value in _level(spec.axes[n], label).items():
                    if ref == "config":
                        config = value
                    elif ref == "stop":
                        stop = float(value)
                    else:
                        params[ref] = value
            p = Point(len(out), block.name, labels, config, stop, block.modes or spec.modes,
                      params)
            ident = repr((p.config, p.stop, p.modes, sorted(p.params.items(), key=str)))
            if ident in seen:
                continue
            seen.add(ident)
            out.append(p)
    if spec.sample is not None:
        n, seed = spec.sample
        keep = sorted(random.Random(seed).sample(range(len(out)), min(n, len(out))))
        out = [out[i] for i in keep]
        for i, p in enumerate(out):
            p.index = i
    # --only last, so a point keeps its index (its row's place) in any subset
    return [p for p in out
            if all(p.labels[n] is not None and any(p.labels[n] == o for o in levels)
                   for n, levels in only.items())]
