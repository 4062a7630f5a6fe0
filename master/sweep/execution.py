"""Running the runs of a sweep on Dask distributed.

By default an embedded ``LocalCluster`` with one single-threaded worker process per core
(pythonfmu FMUs share one interpreter per process, so threads give nothing); with a
scheduler address, the same runs on an existing cluster. The FMUs go to the workers as
a worker plugin (:mod:`.shipping`). A worker that dies mid-run costs only the runs it held:
the scheduler gives them to another worker (Dask's ``allowed-failures``, 3 by default), and
a run whose workers died too often comes back as a failed result naming the cause.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import uuid
from collections.abc import Callable

from distributed.diagnostics.plugin import WorkerPlugin

from fmus.errors import MasterError

from .plan import Task
from .shipping import FmuBundle, FmuShipping
from .worker import one_line, run_task

OnResult = Callable[[dict], None]


class IgnoreSigint(WorkerPlugin):
    """The embedded cluster's workers share the terminal's process group: Ctrl-C is the
    client's to handle (it stops the workers), not a traceback in every worker."""

    name = "semiactive-ftc-local-sigint"
    idempotent = True

    def setup(self, worker) -> None:
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        except ValueError:  # not the worker's main thread: leave it
            pass


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


CONNECT_TIMEOUT = 30.0  # [s] for a scheduler to answer (Dask's own timeout misses a
# server that accepts the connection and never answers: it waited for ever)


def _connect(scheduler: str):
    """A client of the Dask scheduler at ``scheduler``, or one line saying why not (a
    server that never answers, or that is not a Dask scheduler)."""
    from distributed import Client

    box: dict = {}

    def connect() -> None:
        try:
            box["client"] = Client(scheduler, timeout="20s")
        except BaseException as e:  # reported below, in the caller's thread
            box["error"] = e

    thread = threading.Thread(target=connect, name="sftc-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT)
    if thread.is_alive():
        raise MasterError(f"--scheduler {scheduler}: no answer within {CONNECT_TIMEOUT:.0f} "
                          "s (is a Dask scheduler listening there?)")
    if "error" in box:
        raise MasterError(f"--scheduler {scheduler}: cannot connect "
                          f"({one_line(box['error'])}; is a Dask scheduler listening there?)")
    return box["client"]


def _client(workers: int | None, scheduler: str | None):
    from distributed import LocalCluster

    if scheduler is not None:
        client = _connect(scheduler)
        try:
            client.wait_for_workers(1, timeout=60)
        except TimeoutError:
            client.close()
            raise MasterError(f"--scheduler {scheduler}: no worker joined within 60 s"
                              ) from None
        return client, None
    n = workers or default_workers()
    if n < 1:
        raise MasterError(f"--workers {n}: must be >= 1")
    # No dashboard; the scheduler's small HTTP server (health, metrics) on a free port of
    # the loopback interface rather than 8787, which another cluster may hold.
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=None,
                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                           silence_logs=logging.ERROR)
    client = cluster.get_client()
    client.register_plugin(IgnoreSigint())
    return client, cluster


def _failed(task: Task, e: BaseException) -> dict:
    from distributed import KilledWorker

    if isinstance(e, KilledWorker):
        why = (f"worker died while running it, {e.allowed_failures + 1} times "
               f"(KilledWorker; last on {e.last_worker.address})")
    else:
        why = f"not run: {one_line(e)}"
    return {"key": task.key, "metrics": {}, "status": why, "wall_time": None}


def execute(tasks: list[Task], bundle: FmuBundle, on_result: OnResult, *,
            workers: int | None = None, scheduler: str | None = None,
            progress: bool | None = None, describe: Callable[[str], None] | None = None
            ) -> None:
    """Run ``tasks`` (one per distinct key) and call ``on_result`` with each result, in
    completion order. ``progress``: a progress bar on stderr (default: if it is a
    terminal). ``describe`` receives one line naming the cluster."""
    from distributed import as_completed
    from tqdm import tqdm

    client, cluster = _client(workers, scheduler)
    plugin = FmuShipping(bundle)
    futures = {}
    try:
        if describe is not None:
            n = len(client.scheduler_info(n_workers=-1)["workers"])
            where = (f"the cluster at {scheduler}" if scheduler else "a local cluster")
            describe(f"{len(tasks)} runs on {where} ({n} worker{'s' * (n != 1)}); FMUs "
                     f"{bundle.digest[:12]} shipped to the workers")
        client.register_plugin(plugin, name=plugin.name)
        token = uuid.uuid4().hex[:8]
        for t in tasks:
            futures[client.submit(run_task, t, key=f"sftc-run-{t.key}-{token}")] = t
        show = sys.stderr.isatty() if progress is None else progress
        failed = 0
        with tqdm(total=len(tasks), unit="run", desc="sweep", disable=not show,
                  dynamic_ncols=True, file=sys.stderr) as bar:
            bar.set_postfix(failed=0)
            for fut in as_completed(futures):
                task = futures.pop(fut)
                try:
                    result = fut.result()
                except Exception as e:
                    result = _failed(task, e)
                fut.release()
                if result["status"] != "ok":
                    failed += 1
                    bar.set_postfix(failed=failed)
                on_result(result)
                bar.update(1)
    finally:
        for fut in futures:
            fut.cancel()
        try:
            client.unregister_worker_plugin(plugin.name)
        except Exception:
            pass  # not registered, or the cluster is going away
        client.close()
        if cluster is not None:
            cluster.close()
