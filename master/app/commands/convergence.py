"""``semiactive-ftc convergence``: co-simulation against the monolithic reference."""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import options


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "convergence", help="co-simulation vs the monolithic reference at communication "
        "steps 4, 2, 1, 0.5 ms (table and log-log plot)",
        description="Run the bump through the FMUs at communication steps 4, 2, 1 and "
        "0.5 ms and compare each with the monolithic reference (the same closed loop in "
        "one process without FMUs, at 0.1 ms): the largest deviation of zs, zdef and "
        "alpha_hat and the observed order, per mode, as JSON, Markdown and a log-log plot.")
    p.add_argument("--out", default="results/convergence", help="folder (default %(default)s)")
    p.add_argument("--alpha", type=options.efficiency, default=0.5, help="true damper "
                   "efficiency in [0, 1] "
                   "(default %(default)s)")
    p.add_argument("--mode", nargs="+", default=["ftc", "nominal"], choices=["ftc", "nominal"])
    options.add_fmus(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ...engine.slave import stderr_sink
    from .. import convergence
    from ..fmu_files import ensure_fmus
    from ..progress import steps

    fmu_dir = ensure_fmus(args.fmus)
    paths = []
    for mode in args.mode:
        report = convergence.study(fmu_dir, alpha=args.alpha, mode=mode,
                                   sink=stderr_sink(), wrap=steps)
        paths += convergence.write(report, Path(args.out))
        print(Path(paths[-2]).read_text())
    print("written: " + ", ".join(str(p) for p in paths))
    return 0
