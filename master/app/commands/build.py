"""``semiactive-ftc build``: every FMU, the stale ones rebuilt."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from fmus import DEFAULT_OUT

    p = sub.add_parser("build", help="build every FMU (rebuilds only stale ones)")
    p.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default %(default)s)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fmus.build import build_all

    from ..fmu_files import ensure_artifact

    ensure_artifact()

    def report(model: str, path: Path, rebuilt: bool) -> None:
        print(f"{model}: {'building' if rebuilt else 'up to date'} {path}", flush=True)

    build_all(Path(args.out), force=args.force, on_build=report)
    return 0
