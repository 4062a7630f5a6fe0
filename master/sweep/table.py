"""The results table ``runs.parquet``: one row per run (a point in one mode).

Columns: ``point`` (index in the spec's list of points), ``block``, one column per axis
(its label or value; null where the axis is not in the point's block), ``config``,
``mode``, ``stop``, ``step``, ``params`` (JSON of every start value set: what
``run --set`` would take), every metric of :func:`fmus.metrics.run_metrics` (null
where it does not apply or the run failed), ``wall_time`` [s], ``status`` (``ok`` or the
one-line error), ``key`` (the run's key, see :mod:`.plan`), ``spec`` (the digest of the
spec whose point numbers ``point`` counts, :func:`.spec.digest`), ``fmu_digest`` (of the
FMU files the run used), ``metrics_digest`` and ``environment`` (JSON of the worker's
Python, platform, package versions and whether they are the lock's:
:func:`fmus.provenance.environment`). Rows are
sorted by point and mode, so the file's content does not depend on the completion order.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from fmus.errors import OutputError

from ..scenarios.modes import MODES
from .plan import Task
from .spec import Point, Spec

TABLE = "runs.parquet"
HEAD = ("point", "block")
TAIL = ("config", "mode", "stop", "step", "params")
END = ("wall_time", "status", "key", "spec", "fmu_digest", "metrics_digest", "environment")
_TYPES = {"point": pa.int64(), "block": pa.string(), "config": pa.string(),
          "mode": pa.string(), "stop": pa.float64(), "step": pa.float64(),
          "params": pa.string(), "wall_time": pa.float64(), "status": pa.string(),
          "key": pa.string(), "spec": pa.string(), "fmu_digest": pa.string(),
          "metrics_digest": pa.string(), "environment": pa.string()}


_META = b"semiactive-ftc:metrics"


def read(path: Path) -> tuple[list[dict], list[str]]:
    """The rows of an existing table and its metric columns (none if there is no file, or
    only a symlink planted there: it is replaced when the table is written)."""
    path = Path(path)
    if path.is_symlink() or not path.is_file():
        return [], []
    try:
        t = pq.read_table(path)
    except (OSError, pa.ArrowException) as e:
        raise OutputError(f"{path} is not a results table ({' '.join(str(e).split())}): "
                          "move it away or choose another --out") from None
    names = json.loads((t.schema.metadata or {}).get(_META, b"[]"))
    return t.to_pylist(), names


def metric_names(results: list[dict], known: list[str] = ()) -> list[str]:
    """``known`` then the metrics of ``results`` not in it, in their order of appearance."""
    out = dict.fromkeys(known)
    for r in results:
        out.update(dict.fromkeys(r.get("metrics", {})))
    return list(out)


def row(spec: Spec, point: Point, task: Task, result: dict, spec_digest: str = "") -> dict:
    """One table row from a run and its result."""
    r = {"point": point.index, "block": point.block}
    for name in spec.axes:
        r[name] = point.labels[name]
    r.update(config=task.config, mode=task.mode, stop=task.stop, step=task.step,
             params=task.params_json())
    r.update(result.get("metrics", {}))  # flat: a metric is a column
    r.update(wall_time=result.get("wall_time"), status=result["status"], key=task.key,
             spec=spec_digest, fmu_digest=task.build, metrics_digest=task.metrics,
             environment=result.get("environment"))
    return r


def _order(r: dict) -> tuple:
    mode = MODES.index(r["mode"]) if r.get("mode") in MODES else len(MODES)
    return (r.get("point", -1), mode, str(r.get("mode")), r.get("key", ""))


def _axis_type(spec: Spec, name: str) -> pa.DataType:
    axis = spec.axes[name]
    labels = [v for b in spec.blocks for v in b.select[name]] + list(axis.levels)
    if not axis.numeric:
        return pa.string()
    if all(isinstance(v, int) and not isinstance(v, bool) for v in labels):
        return pa.int64()
    return pa.float64()


def to_arrow(rows: list[dict], spec: Spec, metrics: list[str]) -> pa.Table:
    """The rows as a table: fixed columns, the spec's axes, the columns of kept rows that
    the spec no longer has, the ``metrics`` (float64), then wall time and status. An axis
    column whose values have several types (rows of specs that typed it differently) is
    text."""
    rows = sorted(rows, key=_order)
    seen: dict[str, None] = {}
    for r in rows:
        seen.update(dict.fromkeys(r))
    fixed = set(HEAD) | set(TAIL) | set(END)
    axes = [n for n in spec.axes if n not in fixed]
    legacy = [c for c in seen if c not in fixed and c not in spec.axes and c not in metrics]
    columns = [*HEAD, *axes, *legacy, *TAIL, *metrics, *END]
    types = dict(_TYPES)
    types.update({n: _axis_type(spec, n) for n in axes})
    types.update({c: pa.float64() for c in metrics})
    arrays = {}
    for c in columns:
        values = [r.get(c) for r in rows]
        try:
            if types.get(c) == pa.float64():
                values = [None if v is None else float(v) for v in values]
            arrays[c] = pa.array(values, type=types.get(c))
        except (pa.ArrowException, TypeError, ValueError):
            if c not in axes and c not in legacy:
                raise
            # an axis whose labels changed type between the specs of the table's rows
            # (values 30, then levels "slow"): every label kept, as text
            arrays[c] = pa.array([None if v is None else str(v) for v in values],
                                 type=pa.string())
    return pa.table(arrays).replace_schema_metadata({_META: json.dumps(metrics).encode()})


def write(path: Path, rows: list[dict], spec: Spec, metrics: list[str]) -> Path:
    """Write the table atomically (a reader never sees a half-written file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # as a plain file would be, not mkstemp's 0600
        pq.write_table(to_arrow(rows, spec, metrics), tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
