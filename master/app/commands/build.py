"""``semiactive-ftc build``: every FMU, the stale ones rebuilt."""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import options


def register(sub: argparse._SubParsersAction) -> None:
    from fmus import DEFAULT_OUT, DEFAULT_PORTABLE_OUT

    p = sub.add_parser(
        "build", help="build every FMU (rebuilds only stale ones)",
        description=f"Build the eight FMUs (QuarterCar, RoadProfile, FaultProfile, "
        f"FafeEstimator, LpvFtcController, BaselineController, PassiveDamper, Sensors) "
        f"into {DEFAULT_OUT}/, "
        "rebuilding only those older than their sources; the designs they bundle are "
        "synthesized first if missing. The other commands build the FMUs they need "
        "themselves.")
    p.add_argument("--out", default=None, help=f"output folder (default {DEFAULT_OUT}; "
                   f"with --portable {DEFAULT_PORTABLE_OUT})")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    options.add_portable(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fmus import DEFAULT_OUT, DEFAULT_PORTABLE_OUT
    from fmus.build import build_all

    from ..fmu_files import ensure_artifact

    ensure_artifact()

    def report(model: str, path: Path, rebuilt: bool) -> None:
        print(f"{model}: {'building' if rebuilt else 'up to date'} {path}", flush=True)

    out = args.out or (DEFAULT_PORTABLE_OUT if args.portable else DEFAULT_OUT)
    build_all(Path(out), force=args.force, on_build=report, portable=args.portable)
    return 0
