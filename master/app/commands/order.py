"""``semiactive-ftc order``: the stepping order derived for each system of a scenario."""

from __future__ import annotations

import argparse

from .. import options


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("order", help="the Gauss-Seidel stepping order derived for each "
                       "system of a scenario, and why")
    options.add_scenario(p)
    options.add_fmus(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ...engine.order import derive_order
    from ...scenarios import SCENARIOS
    from ..fmu_files import ensure_fmus

    fmu_dir = ensure_fmus(args.fmus)
    shown: dict[str, str] = {}
    for r in SCENARIOS[args.scenario](fmu_dir):
        _, text = derive_order(r.system)
        key = text + repr([(c.src, c.dst) for c in r.system.connections])
        if key in shown:
            print(f"run {r.name}: same connections and order as run {shown[key]}\n")
            continue
        shown[key] = r.name
        print(f"run {r.name} ({r.label}):\n{text}\n")
    return 0
