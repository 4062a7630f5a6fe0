"""A plain ecospy script: run an SSP archive at a fixed step and write the signals to CSV.

    python benchmarks/ecospy_run.py SYSTEM.ssp OUT.csv --stop 6 --step 1e-3 SIGNAL...

What a user of ecospy writes to run the archive that ``semiactive-ftc export-ssp`` made
(imports ecospy only): the whole-process counterpart of ``semiactive-ftc simulate
SYSTEM.ssp --quiet`` in benchmarks/bench_master.py. Signals as ``instance.variable``.
"""

from __future__ import annotations

import argparse
import sys


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("ssp")
    p.add_argument("out")
    p.add_argument("--stop", type=float, required=True)
    p.add_argument("--step", type=float, required=True)
    p.add_argument("signals", nargs="+")
    a = p.parse_args()
    from ecospy import EcosLib, EcosSimulation

    EcosLib.set_log_level("err")
    sim = EcosSimulation(step_size=a.step, ssp_path=a.ssp)
    try:
        sim.add_csv_writer(a.out, identifiers=[s.replace(".", "::", 1) for s in a.signals])
        if not sim.init(0.0, "initialValues"):
            print(f"ecos init failed: {EcosLib.get_last_error()}", file=sys.stderr)
            return 1
        for _ in range(round(a.stop / a.step)):
            sim.step()
        sim.terminate()
    finally:
        sim.free()
    return 0


if __name__ == "__main__":
    sys.exit(main())
