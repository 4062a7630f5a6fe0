"""``semiactive-ftc host-env``: the environment a non-Python host needs for these FMUs."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("host-env", help="print the environment (LD_PRELOAD, PYTHONHOME, "
                       "PYTHONPATH) a non-Python host needs to run these FMUs")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ...interop.hosts import host_env_lines

    print(host_env_lines())
    return 0
