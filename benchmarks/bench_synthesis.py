"""Wall time of the whole synthesis (LMI designs + verification), not a test.

    .venv/bin/python benchmarks/bench_synthesis.py [--repeat N]

Reports the median of N runs of ``synthesis.build_artifact`` in one process (imports and
solver set-up of the first run excluded by a warm-up run) and the cold time of the first
run; target under 5 s on this machine.
"""

from __future__ import annotations

import argparse
import statistics
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    n = ap.parse_args().repeat
    t0 = time.perf_counter()
    from synthesis import build_artifact

    build_artifact()
    cold = time.perf_counter() - t0
    walls = []
    for _ in range(n):
        t = time.perf_counter()
        build_artifact()
        walls.append(time.perf_counter() - t)
    print(f"synthesis: cold (imports + first run) {cold:.2f} s; warm median of {n} "
          f"{statistics.median(walls):.2f} s (min {min(walls):.2f}, max {max(walls):.2f})")


if __name__ == "__main__":
    main()
