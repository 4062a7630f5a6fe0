"""What a worker process does for one run: build the system, simulate, compute metrics.

Each process keeps its FMU instances in one :class:`~master.engine.slave.SlavePool`
(fmi2Reset between runs, as ``semiactive-ftc run`` does). Runs in one process are
serialised by a lock: pythonfmu FMUs share the process's interpreter, so a second thread
would gain nothing, and the pool is not meant for concurrent use. A run never raises: a
failure is its result, ``status`` the one-line error.
"""

from __future__ import annotations

import atexit
import json
import threading
import time

from fmus import metrics, provenance
from fmus.errors import MasterError

from ..engine.cosim import simulate
from ..engine.slave import SlavePool
from ..scenarios import overrides
from ..scenarios.modes import mode_system
from . import shipping
from .plan import Task, metrics_digest

_LOCK = threading.Lock()
_POOL: SlavePool | None = None


def _pool() -> SlavePool:
    global _POOL
    if _POOL is None:
        _POOL = SlavePool()
        atexit.register(_POOL.close)
    return _POOL


class _FirstError:
    """Log sink: prints nothing, keeps the first FMU error (the root cause, when one FMU's
    bad parameter makes another one fail first, e.g. a NaN alpha reaching the plant)."""

    def __init__(self) -> None:
        self.first: str | None = None

    def __call__(self, instance: str, status: int, message: str) -> None:
        if status >= 3 and self.first is None:
            self.first = f"[{instance}] {message}"


def one_line(e: BaseException) -> str:
    text = str(e) if isinstance(e, MasterError) else f"{type(e).__name__}: {e}"
    return " ".join(text.split()) or type(e).__name__


def _environment_json() -> str:
    return json.dumps(provenance.environment().as_dict(), sort_keys=True)


def run_task(task: Task) -> dict:
    """The result of one run: ``key``, ``metrics``, ``wall_time`` [s], ``status`` (``ok`` or
    the one-line error), ``environment`` (JSON of this worker's
    :func:`fmus.provenance.environment`) and, when ``task.traces``, the recorded ``trace``
    (a Result)."""
    with _LOCK:
        t0 = time.perf_counter()
        out: dict = {"key": task.key, "metrics": {}, "status": "ok",
                     "environment": _environment_json()}
        sink = _FirstError()
        try:
            if task.metrics and task.metrics != metrics_digest():
                raise MasterError(f"this worker's metrics and master code ({metrics_digest()}"
                                  f") are not the client's ({task.metrics}): install the "
                                  "same semiactive-ftc on the workers")
            system = mode_system(task.mode, shipping.fmu_folder(task.digest), task.config)
            overrides.apply(system, dict(task.params))
            res = simulate(system, task.stop, task.step, sink=sink, pool=_pool())
            out["metrics"] = metrics.run_metrics(res)
            if task.traces:
                out["trace"] = res
        except MasterError as e:
            out["status"] = one_line(e)
            if sink.first is not None and sink.first.split("] ", 1)[1] not in str(e):
                out["status"] += " " + one_line(MasterError(f"(first FMU error: {sink.first})"))
            if task.traces and e.result is not None:
                out["trace"] = e.result
        except Exception as e:  # a run's failure is its row, never the end of the sweep
            out["status"] = one_line(e)
        out["wall_time"] = time.perf_counter() - t0
        return out
