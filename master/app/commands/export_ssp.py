"""``semiactive-ftc export-ssp``: a self-contained SSP 1.0 archive of a scenario."""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import options


def register(sub: argparse._SubParsersAction) -> None:
    from fmus import DEFAULT_PORTABLE_OUT

    from ...interop.ssp import SCENARIOS

    p = sub.add_parser("export-ssp", help="write a self-contained SSP 1.0 archive of a "
                       "scenario for third-party tools")
    p.add_argument("scenario", choices=sorted(SCENARIOS),
                   help="bump: the paper's loop in five FMUs (QuarterCar, FafeEstimator, "
                   "LpvFtcController, RoadProfile, FaultProfile; six with --config "
                   "realistic: and Sensors); passive: the c_min damper (F_req = 0); "
                   "passive_c0: the PassiveDamper FMU with c0")
    p.add_argument("--mode", choices=["nominal", "ftc"], default="ftc",
                   help="controller mode of the bump scenario (default %(default)s)")
    p.add_argument("--config", choices=["paper", "realistic"], default="paper",
                   help="paper: noise-free plant signals into estimator and controller; "
                   "realistic: Sensors FMU, estimator and controller on measurements only "
                   "(default %(default)s)")
    p.add_argument("--out", default=None, help="output .ssp (default "
                   "results/ssp/SCENARIO[_MODE][_realistic][_portable].ssp)")
    options.add_fmus(p)
    options.add_portable(p, options.PORTABLE_HELP + f"; from {DEFAULT_PORTABLE_OUT} (built "
                         "where stale) unless --fmus is given")
    options.add_set(p, options.SET_HELP + "; written as the archive's start values")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ...interop import ssp
    from ..fmu_files import ensure_fmus

    out = Path(args.out) if args.out else None
    print(ssp.export(args.scenario, args.mode, out,
                     ensure_fmus(args.fmus, portable=args.portable),
                     overrides=args.set, config=args.config, portable=args.portable))
    return 0
