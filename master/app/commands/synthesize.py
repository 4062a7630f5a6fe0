"""``semiactive-ftc synthesize``: the LMI designs and their checks (its own parser:
:func:`synthesis.main_synthesize` takes the rest of the command line)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("synthesize", add_help=False,
                       help="run the LMI designs and their checks ([--out FILE] [--json])")
    p.set_defaults(func=run, rest=[])


def run(args: argparse.Namespace) -> int:
    from synthesis import main_synthesize

    return main_synthesize(args.rest)
