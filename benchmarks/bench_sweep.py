"""Benchmark of the sweep engine: runs per second on 1 and 2 local workers, and
the engine's overhead per run over a bare run of the same point.

    .venv/bin/python benchmarks/bench_sweep.py [--runs 12] [--stop 6] [--out FILE.md]

The runs: the 6 s bump in FTC mode at ``--runs`` points (alpha0 0.300, 0.301, ...; the same
cost per run). Measured:

* ``bare``: the same systems run one after the other in this process with
  ``master.engine.cosim.simulate`` and ``fmus.metrics.run_metrics`` on one SlavePool,
  as ``semiactive-ftc run`` runs its runs (the first run, which instantiates, excluded);
  each bare run is followed by the same point through the sweep's run function in a
  thread (what a Dask worker executes, without Dask), so the two see the same load;
* ``sweep, W workers``: ``master.sweep.execution.execute`` of N such runs on an embedded
  LocalCluster of W workers (FMU shipping, Dask scheduling, the worker's pool and metrics
  included), each completion time-stamped. Steady throughput = (N - W) / (t_N - t_W),
  t_k the k-th completion: from the moment every worker has finished its first run (paid
  once per sweep: starting the cluster and the workers, importing, instantiating the
  FMUs) to the last; the once-per-sweep cost is reported apart (t_W).

Runs per second = the steady throughput. Overhead per run = (1 / throughput on 1 worker)
/ bare cost - 1. The machine's load average is printed with every measurement: the targets
(2 workers >= 1.8x one worker, overhead <= 10 %) assume 2 idle cores. Not a test.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def _tasks(n: int, offset: int, stop: float, fmu_dir: Path):
    from master.sweep.plan import Task, run_key
    from master.sweep.shipping import FmuBundle

    files = sorted(fmu_dir.glob("*.fmu"))
    bundle = FmuBundle.read(files)
    tasks = []
    for k in range(offset, offset + n):
        params = (("fault.alpha0", round(0.3 + 0.001 * k, 4)),)
        key = run_key("paper", "ftc", stop, 1e-3, params, bundle.digest)
        tasks.append(Task(key, k, "ftc", "paper", stop, 1e-3, params, bundle.digest))
    return tasks, bundle


def bare(n: int, stop: float, fmu_dir: Path) -> tuple[list[float], list[float]]:
    """Wall times of n + 1 bare runs in this process on one pool, each followed by the same
    point through the sweep's run function (``master.sweep.worker.run_task``, in a thread
    as on a Dask worker): interleaved, so both see the same load."""
    import threading

    from fmus import metrics
    from master.engine.cosim import simulate
    from master.engine.slave import SlavePool
    from master.scenarios import overrides
    from master.scenarios.modes import mode_system
    from master.sweep import shipping
    from master.sweep.worker import run_task

    tasks, bundle = _tasks(n + 1, 0, stop, fmu_dir)
    shipping.register_local(bundle.digest, fmu_dir)
    walls, in_task = [], []
    with SlavePool() as pool:
        for t in tasks:
            t0 = time.perf_counter()
            system = overrides.apply(mode_system("ftc", fmu_dir), dict(t.params))
            res = simulate(system, stop, 1e-3, pool=pool, sink=lambda *a: None)
            metrics.run_metrics(res)
            walls.append(time.perf_counter() - t0)
            th = threading.Thread(target=run_task, args=(t,))
            t0 = time.perf_counter()
            th.start()
            th.join()
            in_task.append(time.perf_counter() - t0)
    return walls, in_task


def sweep(n: int, offset: int, stop: float, workers: int, fmu_dir: Path) -> list[float]:
    """Completion times [s] of n runs on a fresh local cluster, from the call."""
    from master.sweep.execution import execute

    tasks, bundle = _tasks(n, offset, stop, fmu_dir)
    done: list[float] = []
    failed = []
    t0 = time.perf_counter()

    def on_result(r: dict) -> None:
        done.append(time.perf_counter() - t0)
        if r["status"] != "ok":
            failed.append(r)

    execute(tasks, bundle, on_result, workers=workers, progress=False)
    if failed:
        raise SystemExit(f"a benchmark run failed: {failed[0]['status']}")
    return done


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=12, help="N (default %(default)s)")
    ap.add_argument("--stop", type=float, default=6.0, help="run length in s")
    ap.add_argument("--out", default=None, help="also write the table to this file")
    args = ap.parse_args()
    from fmus.build import DEFAULT_OUT, build_all

    build_all(DEFAULT_OUT)
    n, stop = args.runs, args.stop
    lines = [f"Sweep engine, {n} runs of the {stop:g} s bump in FTC mode; "
             f"nproc {os.cpu_count()}, {platform.processor() or platform.machine()}, "
             f"Python {platform.python_version()}", ""]
    print(lines[0], file=sys.stderr)
    print(f"bare ... ({_load()})", file=sys.stderr)
    walls, in_task = bare(n, stop, DEFAULT_OUT)
    bare_run = statistics.median(walls[1:])
    task_run = statistics.median(in_task[1:])
    lines.append(f"- bare run (in-process, pooled, median of {n}): {bare_run:.3f} s; the "
                 f"sweep's run function on the same points, interleaved, in a thread: "
                 f"{task_run:.3f} s ({100 * (task_run / bare_run - 1):+.1f} %) ({_load()})")
    per_run = {}
    for w in (1, 2):
        print(f"sweep, {w} worker(s) ... ({_load()})", file=sys.stderr)
        done = sweep(n, 100 * w, stop, w, DEFAULT_OUT)
        rate = (n - w) / (done[-1] - done[w - 1])
        per_run[w] = 1.0 / rate
        lines.append(f"- sweep, {w} worker{'s' * (w > 1)}: {n} runs in {done[-1]:.2f} s; "
                     f"steady {rate:.2f} runs/s ({per_run[w]:.3f} s per run); first "
                     f"{w} run{'s' * (w > 1)} done after {done[w - 1]:.2f} s (cluster start, "
                     f"imports, instantiation) ({_load()})")
    speedup = per_run[1] / per_run[2]
    overhead = per_run[1] / bare_run - 1.0
    lines += ["", f"- 2 workers / 1 worker: {speedup:.2f}x runs/s (target >= 1.8: "
              f"{'met' if speedup >= 1.8 else 'not met'})",
              f"- overhead per run, sweep on 1 worker over a bare run: {100 * overhead:+.1f} % "
              f"(target <= 10 %: {'met' if overhead <= 0.10 else 'not met'})"]
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
