"""``semiactive-ftc sweep``: the points of a TOML sweep spec on Dask."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fmus.errors import MasterError

from .. import options


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run the points of a TOML sweep spec in several modes "
                       "on Dask (local worker processes or a cluster); results table "
                       "DIR/runs.parquet, DIR/summary.md and heatmaps")
    p.add_argument("spec", help="SPEC.toml (format: docs/sweeps.md; e.g. "
                   "sweeps/smoke.toml, sweeps/envelope.toml)")
    p.add_argument("--out", required=True, help="results folder; a rerun into the same "
                   "folder skips the runs already done")
    p.add_argument("--workers", type=int, default=None, help="local worker processes, "
                   "single-threaded (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="run on an "
                   "existing Dask cluster, e.g. tcp://host:8786 (the FMUs are shipped to its "
                   "workers; they need this package installed)")
    p.add_argument("--only", action="append", default=[], metavar="AXIS=LEVEL[,LEVEL]",
                   help="run only these levels of an axis (repeatable), e.g. "
                   "--only config=paper")
    p.add_argument("--traces", action="store_true", help="also write every run's recorded "
                   "signals as DIR/traces/KEY.csv (default: metrics only)")
    options.add_fmus(p)
    options.add_quiet(p, "no progress bar or messages")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ...sweep.runner import run_sweep
    from ..fmu_files import ensure_fmus

    if args.workers is not None and args.scheduler is not None:
        raise MasterError("--workers and --scheduler: choose one (the cluster at "
                          "--scheduler has its own workers)")
    try:
        o = run_sweep(Path(args.spec), Path(args.out), ensure_fmus(args.fmus, quiet=args.quiet),
                      workers=args.workers, scheduler=args.scheduler, only=args.only,
                      traces=args.traces, progress=False if args.quiet else None,
                      log=(lambda s: None) if args.quiet else
                      (lambda s: print(s, file=sys.stderr)))
    except KeyboardInterrupt:
        print(f"semiactive-ftc: sweep interrupted; the runs done are in {args.out}",
              file=sys.stderr)
        return 130
    print(f"{o.runs} runs: {o.executed} run now, {o.reused} reused, {o.failed} failed; "
          f"{o.wall:.1f} s; results in {o.table} and {o.summary}")
    if o.failed:
        print(f"semiactive-ftc: {o.failed} of {o.runs} runs failed (column status of "
              f"{o.table}, listed in {o.summary})", file=sys.stderr)
        return 1
    return 0
