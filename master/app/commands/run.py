"""``semiactive-ftc run``: co-simulate a scenario with the fmpy master into a results
folder (:mod:`master.app.scenario_run`)."""

from __future__ import annotations

import argparse
import hashlib
import shlex
from pathlib import Path

from fmus.errors import MasterError, OverrideError

from ...scenarios import STEP, STOP_TIME
from .. import options

ADAPTIVE_OPTIONS = ("rtol", "atol", "h_min", "h_max")


def register(sub: argparse._SubParsersAction) -> None:
    from ...engine.cosim import SCHEMES

    p = sub.add_parser("run", help="co-simulate a scenario with the fmpy master")
    options.add_scenario(p)
    p.add_argument("--out", default=None, help="results folder (default results/SCENARIO; "
                   "a run that differs from the scenario's own, by --set, --step, --stop, "
                   "--algorithm or --order, goes to a folder of its own named after the "
                   "differences, e.g. results/bump_fault.alpha0=0.7_road.speed=60)")
    p.add_argument("--step", type=options.seconds, default=STEP, help="communication step in s "
                   "(default %(default)s)")
    p.add_argument("--stop", type=options.seconds, default=None, help=f"stop time in s (default "
                   f"{STOP_TIME:g}; the rough scenarios: 600)")
    options.add_fmus(p)
    p.add_argument("--algorithm", choices=[*SCHEMES, "adaptive"], default="gauss-seidel",
                   help="coupling scheme: fixed-step Gauss-Seidel, Jacobi or OMSimulator's "
                   "(Jacobi stepping, propagation in dependency order), or a variable "
                   "step with error control and rollback (Gauss-Seidel; default %(default)s)")
    p.add_argument("--order", choices=["declared", "derived"], default="declared",
                   help="stepping order: the scenario's, or derived from the connections "
                   "and the FMUs' declared dependencies (see 'order SCENARIO')")
    p.add_argument("--rtol", type=float, default=None, help="adaptive: relative tolerance "
                   "of the input defect (default 1e-3)")
    p.add_argument("--atol", default=None, help="adaptive: absolute tolerance, one value or "
                   "instance.input=VALUE,... with *=VALUE for the rest (default 1e-9)")
    p.add_argument("--h-min", type=options.seconds, default=None,
                   help="adaptive: smallest step in s "
                   "(default 1.25e-4; steps are h_min * 2**k, --step is the first)")
    p.add_argument("--h-max", type=options.seconds, default=None,
                   help="adaptive: largest step in s "
                   "(default 0.064)")
    options.add_quiet(p, "no progress output and no adaptive statistics on screen (they are "
                      "in each run's JSON)")
    options.add_iterate_loops(p)
    options.add_strict(p)
    options.add_set(p, options.RUN_SET_HELP)
    p.set_defaults(func=run)


MAX_NAME = 100  # longest folder name spelled out; a longer one ends in a digest


def _text(value: object) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(value) if isinstance(value, float) else str(value)


def variant(args: argparse.Namespace, given: dict[str, object] | None = None) -> list[str]:
    """How the run differs from the scenario's own: ``jacobi``, ``derived``,
    ``step=0.0005``, ``stop=3``, ``road.speed=60`` (assignments sorted by name, a run
    pattern spelled ``RUN-``): the parts of its default folder name."""
    parts = [] if args.algorithm == "gauss-seidel" else [args.algorithm]
    parts += ["derived"] if args.order == "derived" else []
    parts += [] if args.step == STEP else [f"step={_text(args.step)}"]
    parts += [] if args.stop is None else [f"stop={_text(args.stop)}"]
    parts += [f"{ref.replace(':', '-').replace('*', 'all').replace('?', '_')}={_text(v)}"
              for ref, v in sorted((given or {}).items())]
    return parts


def default_out(args: argparse.Namespace, given: dict[str, object] | None = None) -> Path:
    """results/SCENARIO for the scenario as it is, else results/SCENARIO_PART_PART...
    (:func:`variant`): a variant never overwrites the scenario's own results, and the
    same variant always goes to the same folder."""
    name = "_".join([args.scenario, *variant(args, given)])
    name = name.replace("/", "-")
    if len(name) > MAX_NAME:
        digest = hashlib.sha256(name.encode()).hexdigest()[:10]
        name = f"{name[:MAX_NAME - 11]}-{digest}"
    return Path("results") / name


def command_line(args: argparse.Namespace) -> str:
    """The ``semiactive-ftc run`` command that reproduces this run, for the records."""
    argv = ["semiactive-ftc", "run", args.scenario]
    defaults = {"step": STEP, "stop": None, "algorithm": "gauss-seidel", "order": "declared",
                "rtol": None, "atol": None, "h_min": None, "h_max": None, "iterate_loops": 0,
                "fmus": None, "out": None}
    for key, default in defaults.items():
        value = getattr(args, key)
        if value != default:
            argv += [f"--{key.replace('_', '-')}", _text(value)]
    argv += ["--strict"] if args.strict else []
    for assignment in args.set:
        argv += ["--set", assignment]
    return shlex.join(argv)


def parse_atol(text: str | None) -> float | dict[str, float] | None:
    """``--atol``: one value, or ``instance.input=VALUE,...`` (``*=VALUE`` for the rest)."""
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        pass
    out: dict[str, float] = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[name.strip()] = float(value)
        except ValueError:
            raise MasterError(f"--atol {text!r}: expected a number or NAME=VALUE,... "
                              f"(NAME an input 'instance.variable' or '*')") from None
    return out


def _check_adaptive(args: argparse.Namespace) -> None:
    """The adaptive options only with the adaptive master, which needs rtol and atol."""
    if args.algorithm != "adaptive":
        given = [f"--{k.replace('_', '-')}" for k in ADAPTIVE_OPTIONS
                 if getattr(args, k) is not None]
        if given:
            raise MasterError(f"{', '.join(given)}: only with --algorithm adaptive")
    elif args.rtol is None or args.atol is None:
        raise MasterError("--algorithm adaptive needs explicit --rtol and --atol: the error "
                          "it controls is the inputs' zero-order-hold defect, whose right "
                          "size depends on each input (docs/master.md gives the "
                          "tolerances validated on the bump)")


def run(args: argparse.Namespace) -> int:
    from ...engine.slave import SlavePool
    from ...scenarios import SCENARIOS, overrides
    from .. import summary
    from ..fmu_files import ensure_fmus
    from ..scenario_run import RunOptions, inputs, run_scenario, setup

    _check_adaptive(args)
    fmu_dir = ensure_fmus(args.fmus, quiet=args.quiet)
    runs = SCENARIOS[args.scenario](fmu_dir)
    try:
        given = overrides.apply_to_runs(runs, args.set)
    except OverrideError as e:  # a name it does not know: say where the names are
        if "no instance" not in str(e) and "has no parameter" not in str(e):
            raise
        raise OverrideError(f"{e} ('semiactive-ftc describe {args.scenario}' lists what "
                            "--set can set)") from None
    own_stop = {r.extra.get("stop", STOP_TIME) for r in runs}
    naming = args if own_stop != {args.stop} else argparse.Namespace(**{**vars(args),
                                                                         "stop": None})
    out = Path(args.out) if args.out else default_out(naming, given)
    atol = parse_atol(args.atol)
    if isinstance(atol, dict):
        known = set().union(*(inputs(r.system) for r in runs))
        unknown = sorted(set(atol) - known - {"*"})
        if unknown:
            raise MasterError(f"--atol for unknown inputs {unknown}; the connected inputs of "
                              f"scenario {args.scenario}: {sorted(known)}")
    opts = RunOptions(step=args.step, stop=args.stop, algorithm=args.algorithm,
                      order=args.order, rtol=args.rtol, atol=atol, h_min=args.h_min,
                      h_max=args.h_max, iterate_loops=args.iterate_loops, strict=args.strict,
                      quiet=args.quiet)
    about = setup(args.scenario, runs, opts, tuple(args.set), command_line(args))
    with SlavePool() as pool:  # the runs share instances: fmi2Reset between runs
        names = run_scenario(args.scenario, runs, out, opts, pool, about)
    alphas = {r.name: (None if r.alpha != r.alpha else r.alpha) for r in runs}
    print("\n".join(summary.lines(out, names, alphas)))
    return 0
