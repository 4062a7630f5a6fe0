"""``semiactive-ftc plot``: result CSVs against time, one subplot per unit."""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import options


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="plot result CSVs against time, one subplot per unit")
    p.add_argument("csv", nargs="+", help="RESULT.csv (time, then instance.variable "
                   "columns); several are overlaid")
    p.add_argument("--vars", action="append", default=None, metavar="VAR[,VAR...]",
                   help="columns to plot: names or shell patterns ('plant.z*'), "
                   "comma-separated, repeatable; default: every column that varies (at "
                   "most 32)")
    p.add_argument("--out", default=None, help="PNG to write (default: the first CSV's "
                   "name with .png; in a run's results folder it goes when the next run "
                   "into that folder replaces it, which plot then says)")
    options.add_fmus(p, "folder of FMUs whose modelDescription gives the units (default: "
                     "the build folder, if it exists; nothing is built)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..plot_csv import plot

    print(plot([Path(c) for c in args.csv], Path(args.out) if args.out else None, args.vars,
               Path(args.fmus) if args.fmus else None))
    return 0
