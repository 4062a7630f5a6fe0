"""``semiactive-ftc host-env``: the environment a non-Python host needs for these FMUs."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "host-env", help="print LD_PRELOAD, PYTHONHOME and PYTHONPATH for a host that wants "
        "to choose the Python the FMUs run in (optional)",
        description="Print, as shell exports, the LD_PRELOAD, PYTHONHOME and PYTHONPATH of "
        "this Python, for a non-Python host that wants to choose the Python the FMUs run "
        "in. No host needs them: without them an FMU starts the Python recorded when it "
        "was built.")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ...interop.hosts import host_env_lines

    print(host_env_lines())
    return 0
