"""``semiactive-ftc sweep``: spec -> runs -> Dask -> ``runs.parquet`` -> summary.

A rerun into the same folder reuses every successful run of the table whose key (point
parameters, mode, digests of the FMU files it uses and of the metrics) is planned again,
and runs the rest (failed runs too). Every other row stays in the table while the FMU
files it used are unchanged and the metrics are the same: ``--only`` subsets, a
passive-only spec and other specs add up (each row names its spec, ``spec``: the summary
compares the modes of a point within the spec being run only); rows whose FMU files were
rebuilt or whose metrics changed are dropped. The table is written again at least every
:data:`CHECKPOINT` seconds while the sweep runs, so an interrupted sweep loses little.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from fmus.errors import OutputError

from ..engine import results as results_io
from . import report, table
from .execution import execute
from .plan import builds, plan
from .spec import SpecError, digest, load, parse_only, points

CHECKPOINT = 15.0  # [s]
LOCK = ".sweep.lock"
TRACES = "traces"


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold ``out/.sweep.lock`` (flock) for the whole sweep: two sweeps into one folder
    would each rewrite the table from their own view and lose the other's rows."""
    out.mkdir(parents=True, exist_ok=True)
    if (out / LOCK).is_symlink():  # planted: removed, never followed
        (out / LOCK).unlink()
    fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
    with os.fdopen(fd, "a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputError(f"{out}: another sweep is writing into this folder (lock "
                            f"{out / LOCK}); wait for it or choose another --out") from None
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


@dataclass
class Outcome:
    runs: int  # rows of this sweep (its points times their modes)
    executed: int  # distinct runs executed now
    reused: int  # rows whose result came from the existing table
    failed: int  # rows of this sweep whose status is not ok
    dropped: int  # rows of other FMU builds removed from the table
    wall: float  # [s] of the whole command
    table: Path
    summary: Path


def run_sweep(spec_path: Path, out: Path, fmu_dir: Path, *, workers: int | None = None,
              scheduler: str | None = None, only: list[str] = (), traces: bool = False,
              progress: bool | None = None,
              log: Callable[[str], None] = lambda s: print(s, file=sys.stderr)) -> Outcome:
    t0 = time.perf_counter()
    spec = load(spec_path)
    pts = points(spec, parse_only(list(only), spec))
    if not pts:
        raise SpecError(f"{spec_path}: no point to run" + (" with --only" if only else ""))
    tasks, bundle = plan(spec, pts, fmu_dir, traces=traces)
    out = Path(out)
    with _locked(out):
        return _run(spec, pts, tasks, bundle, out, Path(fmu_dir), workers, scheduler,
                    progress, log, t0)


def _current(old: list[dict], fmu_dir: Path, code: str) -> list[dict]:
    """The rows of ``old`` whose FMU files are those of ``fmu_dir`` now and whose metrics
    are ``code``'s."""
    now = builds(fmu_dir, {(r.get("config"), r.get("mode")) for r in old
                           if isinstance(r.get("config"), str) and isinstance(r.get("mode"), str)})
    return [r for r in old if r.get("metrics_digest") == code and r.get("fmu_digest")
            and r.get("fmu_digest") == now.get((r.get("config"), r.get("mode")))]


def _run(spec, pts, tasks, bundle, out: Path, fmu_dir: Path, workers, scheduler, progress,
         log, t0: float) -> Outcome:
    by_index = {p.index: p for p in pts}
    path = out / table.TABLE
    old, old_metrics = table.read(path)
    code = tasks[0].metrics
    same = _current(old, fmu_dir, code)
    mine = digest(spec)
    planned = {t.key for t in tasks}
    kept = [r for r in same if r.get("spec") != mine or r.get("key") not in planned]
    results: dict[str, dict] = {}
    for r in same:
        if r.get("key") in planned and r.get("status") == "ok":
            results[r["key"]] = {"metrics": {m: r.get(m) for m in old_metrics if m in r},
                                 "wall_time": r.get("wall_time"), "status": "ok",
                                 "environment": r.get("environment")}
    todo = {}
    for t in tasks:
        if t.key not in results:
            todo.setdefault(t.key, t)
    reused = sum(t.key in results for t in tasks)
    log(f"sweep {spec.name}: {len(pts)} points, {len(tasks)} runs"
        + (f"; {reused} already in {path}" if reused else "")
        + (f"; {len(old) - len(same)} rows of other FMU builds or metrics dropped"
           if len(old) > len(same) else ""))

    def rows() -> tuple[list[dict], list[str]]:
        ordered = [results[t.key] for t in tasks if t.key in results]
        names = table.metric_names(ordered, old_metrics)
        return kept + [table.row(spec, by_index[t.point], t, results[t.key], mine)
                       for t in tasks if t.key in results], names

    last = [time.perf_counter()]

    def on_result(res: dict) -> None:
        trace = res.pop("trace", None)
        if trace is not None:
            results_io.write(trace, results_io.real_folder(out / TRACES) / f"{res['key']}.csv")
        results[res["key"]] = res
        if time.perf_counter() - last[0] > CHECKPOINT:
            now_rows, now_names = rows()
            table.write(path, now_rows, spec, now_names)
            last[0] = time.perf_counter()

    try:
        if todo:
            execute(list(todo.values()), bundle, on_result, workers=workers,
                    scheduler=scheduler, progress=progress, describe=log)
    finally:
        all_rows, names = rows()
        if all_rows or path.is_file():
            table.write(path, all_rows, spec, names)
    summary = report.write(out, spec, [r for r in all_rows if r.get("spec") == mine], names,
                           wall=time.perf_counter() - t0)
    failed = sum(1 for t in tasks if results.get(t.key, {}).get("status") != "ok")
    return Outcome(len(tasks), len(todo), reused, failed, len(old) - len(same),
                   time.perf_counter() - t0, path, summary)
