"""``semiactive-ftc cross-check``: FMI cross-check artefacts for every FMU."""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import options


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "cross-check", help="write FMI cross-check artefacts ({Model}_ref.csv, _ref.opt, "
        "_in.csv) for every FMU",
        description="Write the FMI cross-check artefacts of every FMU (the layout of the "
        "modelica/fmi-cross-check repository: {Model}.fmu, {Model}_ref.csv, {Model}_ref.opt, "
        "{Model}_in.csv per model), which another tool's results can be compared with.")
    p.add_argument("--out", default="results/cross-check", help="folder (default %(default)s)")
    options.add_fmus(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ...interop.cross_check import generate
    from ..fmu_files import ensure_fmus

    for folder in generate(Path(args.out), ensure_fmus(args.fmus)):
        print(folder)
    return 0
