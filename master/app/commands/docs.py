"""``semiactive-ftc docs``: docs/interfaces.md written from the code."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "docs", help="write docs/interfaces.md (the FMUs' variables, the signal flow and "
        "the scenarios) from the code",
        description="Write docs/interfaces.md from the code: every FMU's variables (from "
        "their declarations), the signal flow of each configuration and what every "
        "scenario runs. A test checks the committed file is up to date.")
    p.add_argument("--out", default=None, help="folder (default: the repository's docs/)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..interface_doc import DEFAULT_OUT, write

    print(write(Path(args.out) if args.out else DEFAULT_OUT))
    return 0
