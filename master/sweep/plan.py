"""The runs of a sweep: every point in every one of its modes, start values checked.

A run is keyed on what determines its result: the configuration, mode, stop time, step,
every start value set (typed as the FMUs declare them), the digest of the FMU files that
run uses (:func:`build_digest`: a passive run's key is the same in a passive-only sweep
and in a full one) and that of the metrics' definitions (``fmus/metrics.py``: a table
never mixes two), so a rerun with the same ``--out`` skips the runs already done.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from fmus.errors import MasterError

from ..scenarios import overrides
from ..scenarios.modes import mode_system, modes_of
from .shipping import FmuBundle
from .spec import Point, Spec, SpecError


@dataclass(frozen=True)
class Task:
    """One run: what a worker needs to build and simulate it (FMUs apart)."""

    key: str
    point: int
    mode: str
    config: str
    stop: float
    step: float
    params: tuple  # (("instance.variable", value), ...) sorted, typed
    digest: str  # of the FMU files shipped (FmuBundle.digest): where a worker finds them
    traces: bool = False  # return the recorded signals as well
    metrics: str = ""  # metrics_digest() of the client: a worker with others refuses
    build: str = ""  # build_digest() of the FMU files this run uses (the table's fmu_digest)

    def params_json(self) -> str:
        return json.dumps(dict(self.params), sort_keys=True)


def result_code() -> list[Path]:
    """The sources a run's result depends on besides its FMUs: the metrics' definitions
    (``fmus/metrics.py``), the master's engine (``master/engine``: stepping, exchange,
    recording), the scenarios (``master/scenarios``: systems, modes, start values) and the
    worker's run function."""
    from fmus import metrics

    here = Path(__file__).resolve().parent.parent
    return [Path(metrics.__file__), *sorted((here / "engine").glob("*.py")),
            *sorted((here / "scenarios").glob("*.py")), here / "sweep" / "worker.py"]


def metrics_digest() -> str:
    """Digest of :func:`result_code` (names and contents): the table's ``metrics_digest``;
    a row of other code is not reused, and a worker with other code refuses the run."""
    h = hashlib.sha256()
    for f in result_code():
        h.update(f"{f.parent.name}/{f.name}".encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def build_digest(files: list[Path], digests: dict[Path, str]) -> str:
    """Digest of the names and contents of the FMU ``files`` of one run's system
    (``digests``: each file's SHA-256)."""
    text = json.dumps(sorted([Path(f).name, digests[Path(f)]] for f in files))
    return hashlib.sha256(text.encode()).hexdigest()


def file_digests(files) -> dict[Path, str]:
    return {Path(f): hashlib.sha256(Path(f).read_bytes()).hexdigest() for f in files}


def builds(fmu_dir: Path, pairs) -> dict[tuple[str, str], str]:
    """The build digest of each ``(config, mode)`` of ``pairs`` with the FMUs in
    ``fmu_dir`` now (pairs whose system cannot be made are left out)."""
    out, cache = {}, {}
    for config, mode in set(pairs):
        try:
            files = [Path(i.fmu) for i in mode_system(mode, fmu_dir, config).instances]
            if all(f.is_file() for f in files):
                cache.update(file_digests(f for f in files if f not in cache))
                out[config, mode] = build_digest(files, cache)
        except (MasterError, OSError, TypeError):
            continue
    return out


def run_key(config: str, mode: str, stop: float, step: float, params: tuple,
            digest: str, metrics: str = "") -> str:
    text = json.dumps([config, mode, repr(float(stop)), repr(float(step)),
                       [[k, repr(v)] for k, v in params], digest, metrics])
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def plan(spec: Spec, pts: list[Point], fmu_dir: Path, *, traces: bool = False
         ) -> tuple[list[Task], FmuBundle]:
    """The runs of ``pts`` and the FMU files they use, read into a bundle. Every point's
    start values are checked against the systems of its modes (:func:`overrides.resolve`):
    the first bad one stops the sweep before anything runs, one line naming the point."""
    systems: dict[tuple[str, str], object] = {}
    files: set[Path] = set()
    resolved: dict[str, dict] = {}
    known: dict[str, set[str]] = {}  # per configuration: the instances of every mode
    entries = []
    for p in pts:
        try:
            for mode in p.modes:
                if (p.config, mode) not in systems:
                    s = mode_system(mode, fmu_dir, p.config)
                    systems[p.config, mode] = s
                    files |= {Path(i.fmu) for i in s.instances}
            if p.config not in known:
                known[p.config] = {i.name for m in modes_of(p.config)
                                   for i in mode_system(m, fmu_dir, p.config).instances}
            params = _present(p.params, [systems[p.config, m] for m in p.modes],
                              known[p.config])
            ident = repr((p.config, p.modes, sorted(params.items(), key=str)))
            if ident not in resolved:
                resolved[ident] = overrides.resolve(
                    params, [systems[p.config, m] for m in p.modes])
        except MasterError as e:
            raise SpecError(f"{spec.path}: point {p.describe() or p.index} "
                            f"(block {p.block}): {e}") from None
        entries.append((p, resolved[ident]))
    missing = [f for f in files if not f.is_file()]
    if missing:
        raise SpecError(f"FMU file(s) missing: {', '.join(map(str, sorted(missing)))}")
    bundle = FmuBundle.read(sorted(files))
    digest, code = bundle.digest, metrics_digest()
    digests = file_digests(sorted(files))
    build = {k: build_digest([Path(i.fmu) for i in s.instances], digests)
             for k, s in systems.items()}
    tasks = []
    for p, values in entries:
        for mode in p.modes:
            params = tuple(sorted(_relevant(values, systems[p.config, mode]).items()))
            b = build[p.config, mode]
            key = run_key(p.config, mode, p.stop, spec.step, params, b, code)
            tasks.append(Task(key, p.index, mode, p.config, p.stop, spec.step, params,
                              digest, traces, code, b))
    return tasks, bundle


def _present(params: dict, mine: list, known: set[str]) -> dict:
    """``params`` less those of an instance that the point's systems (``mine``) lack but
    another mode's system has (a seed axis that sets ``sensors.seed`` also on a passive
    reference run, which has no Sensors instance); an instance no mode has stays, for
    :func:`overrides.resolve` to refuse."""
    have = {i.name for s in mine for i in s.instances}
    return {ref: v for ref, v in params.items()
            if ref.partition(".")[0] in have or ref.partition(".")[0] not in known}


def _relevant(values: dict, system) -> dict:
    """The start values that apply to ``system`` (others belong to other modes' instances:
    e.g. estimator settings in a passive run), so equal runs get equal keys."""
    names = {i.name: i for i in system.instances}
    out = {}
    for ref, v in values.items():
        inst, _, var = ref.partition(".")
        if inst in names and var in overrides.declared(names[inst].fmu):
            out[ref] = v
    return out
