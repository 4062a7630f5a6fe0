"""Peak memory of a long run: a passive run of 1e5 s recorded every 10 ms.

    .venv/bin/python benchmarks/bench_long_run.py [--stop 1e5] [--step 0.01] [--interval 0.01]

Runs ``semiactive-ftc simulate`` on the exported ``passive`` system (c_min damper, plant,
road, fault) in a child process and reports the child's peak resident set size
(``getrusage(RUSAGE_CHILDREN).ru_maxrss``), the rows written and the wall time. The CSV is
streamed to disk chunk by chunk, so the peak RSS should not depend on the run length; the
table a preallocating recorder would have needed is printed for comparison. Not a test.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=1e5, help="run length in s")
    ap.add_argument("--step", type=float, default=0.01, help="communication step in s")
    ap.add_argument("--interval", type=float, default=0.01, help="output interval in s")
    args = ap.parse_args()

    from fmus.build import DEFAULT_OUT, build_all
    from master.interop import ssp

    build_all(DEFAULT_OUT)
    with tempfile.TemporaryDirectory(prefix="bench_long_") as tmp:
        arch = ssp.export("passive", "ftc", Path(tmp) / "passive.ssp", DEFAULT_OUT)
        out = Path(tmp) / "long.csv"
        cmd = [sys.executable, "-m", "master", "simulate", str(arch), "--stop", repr(args.stop),
               "--step", repr(args.step), "--output-interval", repr(args.interval), "--out",
               str(out), "--quiet"]
        t0 = time.perf_counter()
        r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if r.returncode != 0:
            print(r.stderr, file=sys.stderr)
            return 1
        peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        with open(out) as f:
            cols = len(f.readline().split(","))
            rows = sum(1 for _ in f)
        size = out.stat().st_size
    would = rows * cols * 8
    print(f"run: {args.stop:g} s passive system, step {args.step:g} s, output every "
          f"{args.interval:g} s ({rows} rows x {cols} columns, CSV {size / 2**20:.0f} MiB)")
    print(f"peak RSS of the simulate process: {peak_kib / 1024:.0f} MiB "
          f"(a table preallocated for every row: {would / 2**20:.0f} MiB)")
    print(f"wall time: {wall:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
