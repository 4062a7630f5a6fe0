"""The ``semiactive-ftc`` command line (DESIGN.md, "Command-line contract")."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fmus import metrics, provenance
from fmus.errors import MasterError, OutputError, SemiactiveFtcError

from ..engine import results
from ..engine.cosim import SCHEMES, simulate
from ..engine.slave import SlavePool, Terminated, stderr_sink
from ..scenarios import SCENARIOS, STEP, STOP_TIME, overrides
from .fmu_files import ensure_fmus
from .progress import run_progress, steps


def _cmd_build(args: argparse.Namespace) -> int:
    from fmus.build import ARTIFACT, build_all

    if not ARTIFACT.is_file():
        from synthesis import synthesize

        print(f"synthesis artifact {ARTIFACT} missing: synthesizing ...", file=sys.stderr)
        synthesize(ARTIFACT)

    def report(model: str, path: Path, rebuilt: bool) -> None:
        print(f"{model}: {'building' if rebuilt else 'up to date'} {path}", flush=True)

    build_all(Path(args.out), force=args.force, on_build=report)
    return 0


def _synthesize(argv: list[str]) -> int:
    from synthesis import main_synthesize

    return main_synthesize(argv)


def _write_tables(out: Path, table: dict[str, dict], scenario: str) -> None:
    """``metrics.json`` ({scenario, environment, runs: {run: metrics}}) and ``metrics.md``."""
    results.atomic_write(out / "metrics.json", metrics.table_json(scenario, table))
    results.atomic_write(out / "metrics.md", metrics.table_markdown(table))


def _exit_code(e: SemiactiveFtcError) -> int:
    """130 after Ctrl-C, 143 after SIGTERM (128 + the signal), else 1."""
    return 128 + e.signal if getattr(e, "signal", None) else 1


def _atol(text: str | None) -> float | dict[str, float] | None:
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


def _inputs(system) -> set[str]:
    return {c.dst for c in system.connections} | set(system.signals)


def _simulate_run(run, args: argparse.Namespace, stop: float, progress, pool=None):
    """One run of a scenario with the chosen algorithm and stepping order."""
    system = run.system
    if args.order == "derived":
        from ..engine.order import ordered

        system = ordered(system)
    order = [i.name for i in system.instances]
    if args.algorithm == "adaptive":
        from ..engine.adaptive import simulate_adaptive

        kw: dict = {k: v for k, v in (("rtol", args.rtol), ("h_min", args.h_min),
                                      ("h_max", args.h_max), ("atol", _atol(args.atol)))
                    if v is not None}
        if isinstance(kw.get("atol"), dict):  # per input: those of this run's system
            inputs = _inputs(system)
            kw["atol"] = {k: v for k, v in kw["atol"].items() if k == "*" or k in inputs}
        h_min = kw.get("h_min", 1.25e-4)
        h_max = kw.get("h_max", 6.4e-2)
        kw["h0"] = min(max(args.step, h_min), h_max)
        res = simulate_adaptive(system, stop, sink=stderr_sink(), progress=progress,
                                strict=args.strict, **kw)
    else:
        res = simulate(system, stop, args.step, algorithm=args.algorithm, sink=stderr_sink(),
                       progress=progress, output_interval=run.extra.get("output_interval"),
                       pool=pool, loop_iterations=args.iterate_loops, strict=args.strict)
    res.metadata["order"] = args.order
    res.metadata["stepping_order"] = order
    return res


def default_out(args: argparse.Namespace) -> Path:
    """results/SCENARIO for the default scheme, else results/SCENARIO_ALGORITHM[_derived]:
    another scheme never overwrites the default run's results."""
    tag = "" if args.algorithm == "gauss-seidel" else f"_{args.algorithm}"
    tag += "_derived" if args.order == "derived" else ""
    return Path(f"results/{args.scenario}{tag}")


def _cmd_run(args: argparse.Namespace) -> int:
    if args.algorithm != "adaptive":
        given = [f"--{k.replace('_', '-')}" for k in ("rtol", "atol", "h_min", "h_max")
                 if getattr(args, k) is not None]
        if given:
            raise MasterError(f"{', '.join(given)}: only with --algorithm adaptive")
    elif args.rtol is None or args.atol is None:
        raise MasterError("--algorithm adaptive needs explicit --rtol and --atol: the error "
                          "it controls is the inputs' zero-order-hold defect, whose right "
                          "size depends on each input (README, 'The master', gives the "
                          "tolerances validated on the bump)")
    out = Path(args.out) if args.out else default_out(args)
    fmu_dir = ensure_fmus(args.fmus, quiet=args.quiet)
    runs = SCENARIOS[args.scenario](fmu_dir)
    overrides.apply_to_runs(runs, args.set)
    atol = _atol(args.atol)
    if isinstance(atol, dict):
        known = set().union(*(_inputs(r.system) for r in runs))
        unknown = sorted(set(atol) - known - {"*"})
        if unknown:
            raise MasterError(f"--atol for unknown inputs {unknown}; the connected inputs of "
                              f"scenario {args.scenario}: {sorted(known)}")
    with SlavePool() as pool:  # the runs share instances: fmi2Reset between runs
        return _run_all(args, runs, out, pool)


def _run_all(args: argparse.Namespace, runs, out: Path, pool) -> int:
    """Every run of the scenario into one result set: ``out`` is replaced as a whole when
    all runs and figures are done, or left alone (the partial set goes to
    ``out.incomplete``)."""
    from ..engine.adaptive import summary
    from . import figures

    rs = results.ResultSet(out)  # lock, staging folder: an unwritable --out fails now
    try:
        table: dict[str, dict] = {}
        done = []
        for run in runs:
            if not args.quiet:
                print(f"running {run.name} ({run.label}) ...", file=sys.stderr)
            progress = run_progress(run.name, args.quiet)
            stop = args.stop if args.stop is not None else run.extra.get("stop", STOP_TIME)
            try:
                res = _simulate_run(run, args, stop, progress, pool)
                if args.algorithm == "adaptive" and not args.quiet:
                    print(f"  {summary(res)}", file=sys.stderr)
            except MasterError as e:
                if e.result is not None:
                    results.write(e.result, rs.path(f"{run.name}.csv"))
                if table:
                    _write_tables(rs.staging, table, args.scenario)
                where = rs.abandon()
                kept = (f"results so far, marked incomplete, in {where}; " if where
                        else "nothing was written; ")
                print(f"semiactive-ftc: run {run.name} failed: {e} ({kept}{out} is "
                      "unchanged)", file=sys.stderr)
                return _exit_code(e)
            results.write(res, rs.path(f"{run.name}.csv"))
            table[run.name] = metrics.run_metrics(res, None if run.alpha != run.alpha
                                                  else run.alpha)
            done.append((run, res))
        _write_tables(rs.staging, table, args.scenario)
        pngs = figures.scenario_figures(args.scenario, done, rs.staging)
        rs.commit()
    finally:
        if not rs.closed:  # interrupted outside a run (figures, writing)
            rs.abandon()
    print(f"results in {out}/: " + ", ".join(f"{r.name}.csv" for r, _ in done)
          + ", metrics.json, metrics.md, " + ", ".join(p.name for p in pngs))
    return 0


def _cmd_order(args: argparse.Namespace) -> int:
    from ..engine.order import derive_order

    fmu_dir = ensure_fmus(args.fmus)
    shown: dict[str, str] = {}
    for run in SCENARIOS[args.scenario](fmu_dir):
        _, text = derive_order(run.system)
        key = text + repr([(c.src, c.dst) for c in run.system.connections])
        if key in shown:
            print(f"run {run.name}: same connections and order as run {shown[key]}\n")
            continue
        shown[key] = run.name
        print(f"run {run.name} ({run.label}):\n{text}\n")
    return 0


def _cmd_convergence(args: argparse.Namespace) -> int:
    from . import convergence

    fmu_dir = ensure_fmus(args.fmus)
    paths = []
    for mode in args.mode:
        report = convergence.study(fmu_dir, alpha=args.alpha, mode=mode,
                                   sink=stderr_sink(), wrap=steps)
        paths += convergence.write(report, Path(args.out))
        print(Path(paths[-2]).read_text())
    print("written: " + ", ".join(str(p) for p in paths))
    return 0


def _cmd_export_ssp(args: argparse.Namespace) -> int:
    from ..interop import ssp

    out = Path(args.out) if args.out else None
    print(ssp.export(args.scenario, args.mode, out, ensure_fmus(args.fmus),
                     overrides=args.set, config=args.config))
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ..sweep.runner import run_sweep

    if args.workers is not None and args.scheduler is not None:
        raise MasterError("--workers and --scheduler: choose one (the cluster at "
                          "--scheduler has its own workers)")
    try:
        o = run_sweep(Path(args.spec), Path(args.out), ensure_fmus(args.fmus, quiet=args.quiet),
                      workers=args.workers, scheduler=args.scheduler, only=args.only,
                      traces=args.traces, progress=False if args.quiet else None,
                      log=(lambda s: None) if args.quiet else
                      (lambda s: print(s, file=sys.stderr)))
    except KeyboardInterrupt:
        print(f"semiactive-ftc: sweep interrupted; the runs done are in {args.out}",
              file=sys.stderr)
        return 130
    print(f"{o.runs} runs: {o.executed} run now, {o.reused} reused, {o.failed} failed; "
          f"{o.wall:.1f} s; results in {o.table} and {o.summary}")
    if o.failed:
        print(f"semiactive-ftc: {o.failed} of {o.runs} runs failed (column status of "
              f"{o.table}, listed in {o.summary})", file=sys.stderr)
        return 1
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    import shutil
    import tempfile

    from ..interop import ssp

    path = Path(args.system)
    out = Path(args.out) if args.out else path.with_suffix(".csv")
    if out.suffix.lower() != ".csv":
        raise OutputError(f"--out {out}: the result is a CSV (NAME.csv; its "
                                  "metadata goes to NAME.json beside it)")
    partial = results.incomplete_path(out)
    inputs = [path] + ([path / ssp.SSD_NAME] if path.is_dir() else [])
    results.check_outputs([out, out.with_suffix(".json"), partial,
                           partial.with_suffix(".json")], inputs)
    results.check_writable(out.parent)
    work = Path(tempfile.mkdtemp(prefix="ssp_run_"))
    stream = None
    try:
        try:
            system, exp = ssp.read(path, work, limits=_limits(args))
        except ssp.SspError as e:
            msg = str(e) if str(path) in str(e) else f"{path}: {e}"  # the name once
            print(f"semiactive-ftc: {msg}", file=sys.stderr)
            return 1
        step, stop = ssp.run_times(exp, args.step, args.stop)
        stream = results.CsvStream(out, system.recorded())
        try:
            res = simulate(system, stop, step, start_time=exp.start, algorithm=args.algorithm,
                           sink=stderr_sink(), progress=run_progress(path.name, args.quiet),
                           output_interval=args.output_interval,
                           loop_iterations=args.iterate_loops, stream=stream,
                           strict=args.strict)
        except MasterError as e:
            where = stream.commit(e.result, partial) if e.result is not None else None
            stream = None
            kept = (f"results so far, marked incomplete, in {where}" if where
                    else "nothing was recorded")
            print(f"semiactive-ftc: {e} ({kept}; {out} is unchanged)", file=sys.stderr)
            return _exit_code(e)
        stream.commit(res)
        stream = None
    finally:
        if stream is not None:
            stream.discard()
        shutil.rmtree(work, ignore_errors=True)
    print(f"results in {out} (metadata in {out.with_suffix('.json')})")
    return 0


def _limits(args: argparse.Namespace):
    from ..interop import ssp

    return ssp.Limits(max_bytes=int(args.max_archive_mb * 2**20),
                      max_entries=args.max_archive_entries)


def _cmd_cross_check(args: argparse.Namespace) -> int:
    from ..interop.cross_check import generate

    for folder in generate(Path(args.out), ensure_fmus(args.fmus)):
        print(folder)
    return 0


def _cmd_host_env(args: argparse.Namespace) -> int:
    from ..interop.hosts import host_env_lines

    print(host_env_lines())
    return 0


def _cmd_docs(args: argparse.Namespace) -> int:
    from .interface_doc import DEFAULT_OUT, write

    print(write(Path(args.out) if args.out else DEFAULT_OUT))
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from .plot_csv import plot

    print(plot([Path(c) for c in args.csv], Path(args.out) if args.out else None, args.vars,
               Path(args.fmus) if args.fmus else None))
    return 0


class _VersionAction(argparse.Action):
    """``--version``, computed only when asked (it reads every installed package's
    metadata)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(provenance.version_line())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    from fmus import DEFAULT_OUT  # not fmus.build: simulate needs no build machinery

    ITERATE_HELP = ("resolve algebraic loops (cycles of direct feed-through, refused by "
                    "default) by fixed-point iteration of the connections at every "
                    "communication point, at most N passes; a loop that does not converge "
                    "stops the run")
    STRICT_HELP = ("refuse a communication step outside the range an FMU declares its "
                   "results validated for (default: a warning)")
    SCENARIO_HELP = ("bump: section 5 of the paper (LPV nominal vs LPV-FTC with a 50 %% leak, "
                     "healthy runs, passive c0 and c_min); bump_realistic: the same on the "
                     "Sensors FMU (estimator and controller on measurements only); "
                     "passive: the soft c_min damper "
                     "alone (F_req = 0), leaking and healthy; rough: 600 s of ISO 8608 "
                     "class D with alpha switching 1 <-> 0.3; rough_realistic: the same on the "
                     "Sensors FMU")
    FMUS_HELP = (f"folder of the FMUs to run (default {DEFAULT_OUT}, built where stale; any "
                 "other folder is used as it is, nothing is built into it)")

    SET_HELP = ("start value of a parameter or unconnected input of any instance, "
                "INSTANCE.VARIABLE=VALUE, parsed with its declared type and checked against "
                "its range (repeatable; e.g. --set road.speed=50 --set fault.alpha0=0.7)")
    parser = argparse.ArgumentParser(
        prog="semiactive-ftc",
        description="LPV fault-tolerant semi-active suspension as FMI 2.0 co-simulation FMUs")
    parser.add_argument("--version", action=_VersionAction,
                        help="print the version, the Python and whether the installed "
                        "packages are those of constraints.txt, then exit")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build every FMU (rebuilds only stale ones)")
    p.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default %(default)s)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.set_defaults(func=_cmd_build)

    p = sub.add_parser("synthesize", add_help=False,
                       help="run the LMI designs and their checks ([--out FILE] [--json])")
    p.set_defaults(func=None)  # its own parser: synthesis.main_synthesize

    p = sub.add_parser("run", help="co-simulate a scenario with the fmpy master")
    p.add_argument("scenario", choices=sorted(SCENARIOS), help=SCENARIO_HELP)
    p.add_argument("--out", default=None, help="results folder (default results/SCENARIO, "
                   "results/SCENARIO_ALGORITHM[_derived] for another scheme)")
    p.add_argument("--step", type=float, default=STEP, help="communication step in s "
                   "(default %(default)s)")
    p.add_argument("--stop", type=float, default=None, help=f"stop time in s (default "
                   f"{STOP_TIME:g}; the rough scenarios: 600)")
    p.add_argument("--fmus", default=None, help=FMUS_HELP)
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
    p.add_argument("--h-min", type=float, default=None, help="adaptive: smallest step in s "
                   "(default 1.25e-4; steps are h_min * 2**k, --step is the first)")
    p.add_argument("--h-max", type=float, default=None, help="adaptive: largest step in s "
                   "(default 0.064)")
    p.add_argument("--quiet", action="store_true", help="no progress output and no "
                   "adaptive statistics on screen (they are in each run's JSON)")
    p.add_argument("--iterate-loops", type=int, default=0, metavar="N", help=ITERATE_HELP)
    p.add_argument("--strict", action="store_true", help=STRICT_HELP)
    p.add_argument("--set", action="append", default=[], metavar="INSTANCE.VAR=VALUE",
                   help=SET_HELP)
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("order", help="the Gauss-Seidel stepping order derived for each "
                       "system of a scenario, and why")
    p.add_argument("scenario", choices=sorted(SCENARIOS), help=SCENARIO_HELP)
    p.add_argument("--fmus", default=None, help=FMUS_HELP)
    p.set_defaults(func=_cmd_order)

    from ..interop.ssp import SCENARIOS as SSP_SCENARIOS

    p = sub.add_parser("export-ssp", help="write a self-contained SSP 1.0 archive of a "
                       "scenario for third-party tools")
    p.add_argument("scenario", choices=sorted(SSP_SCENARIOS),
                   help="bump: the paper's four FMUs; passive: the c_min damper (F_req = 0); "
                   "passive_c0: the PassiveDamper FMU with c0")
    p.add_argument("--mode", choices=["nominal", "ftc"], default="ftc",
                   help="controller mode of the bump scenario (default %(default)s)")
    p.add_argument("--config", choices=["paper", "realistic"], default="paper",
                   help="paper: noise-free plant signals into estimator and controller; "
                   "realistic: Sensors FMU, estimator and controller on measurements only "
                   "(default %(default)s)")
    p.add_argument("--out", default=None, help="output .ssp (default "
                   "results/ssp/SCENARIO[_MODE][_realistic].ssp)")
    p.add_argument("--fmus", default=None, help=FMUS_HELP)
    p.add_argument("--set", action="append", default=[], metavar="INSTANCE.VAR=VALUE",
                   help=SET_HELP + "; written as the archive's start values")
    p.set_defaults(func=_cmd_export_ssp)

    p = sub.add_parser("sweep", help="run the points of a TOML sweep spec in several modes "
                       "on Dask (local worker processes or a cluster); results table "
                       "DIR/runs.parquet, DIR/summary.md and heatmaps")
    p.add_argument("spec", help="SPEC.toml (format: README, section Sweeps; e.g. "
                   "sweeps/smoke.toml, sweeps/envelope.toml)")
    p.add_argument("--out", required=True, help="results folder; a rerun into the same "
                   "folder skips the runs already done")
    p.add_argument("--workers", type=int, default=None, help="local worker processes, "
                   "single-threaded (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="run on an "
                   "existing Dask cluster, e.g. tcp://host:8786 (the FMUs are shipped to its "
                   "workers; they need this package installed)")
    p.add_argument("--only", action="append", default=[], metavar="AXIS=LEVEL[,LEVEL]",
                   help="run only these levels of an axis (repeatable), e.g. "
                   "--only config=paper")
    p.add_argument("--traces", action="store_true", help="also write every run's recorded "
                   "signals as DIR/traces/KEY.csv (default: metrics only)")
    p.add_argument("--fmus", default=None, help=FMUS_HELP)
    p.add_argument("--quiet", action="store_true", help="no progress bar or messages")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("simulate", help="run any SSP system with the fmpy master")
    p.add_argument("system", help="SYSTEM.ssp (or .ssd, or an unpacked SSP folder)")
    p.add_argument("--step", type=float, default=None, help="communication step in s "
                   "(default: the file's, else 1 ms)")
    p.add_argument("--stop", type=float, default=None, help="stop time in s (default: "
                   "the file's)")
    p.add_argument("--algorithm", choices=SCHEMES, default="gauss-seidel",
                   help="coupling scheme: Gauss-Seidel in the document's component order, "
                   "Jacobi (every FMU steps with the inputs of the step's start), or "
                   "omsimulator (Jacobi stepping, propagation in dependency order, as "
                   "OMSimulator; default %(default)s)")
    p.add_argument("--out", default=None, help="result CSV (default SYSTEM.csv beside the "
                   "input; metadata in NAME.json; a failed run goes to NAME.incomplete.csv)")
    p.add_argument("--output-interval", type=float, default=None, metavar="DT",
                   help="record every DT s (a multiple of the step; default every step); the "
                   "CSV is written while the run goes, so memory does not grow with it")
    p.add_argument("--iterate-loops", type=int, default=0, metavar="N", help=ITERATE_HELP)
    p.add_argument("--strict", action="store_true", help=STRICT_HELP)
    p.add_argument("--max-archive-mb", type=float, default=512.0, metavar="MB",
                   help="refuse an archive that unpacks to more (default %(default)g MiB)")
    p.add_argument("--max-archive-entries", type=int, default=10000, metavar="N",
                   help="refuse an archive with more entries (default %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("cross-check", help="write FMI cross-check artefacts "
                       "({Model}_ref.csv, _ref.opt, _in.csv) for every FMU")
    p.add_argument("--out", default="results/cross-check", help="folder (default %(default)s)")
    p.add_argument("--fmus", default=None, help=FMUS_HELP)
    p.set_defaults(func=_cmd_cross_check)

    p = sub.add_parser("host-env", help="print the environment (LD_PRELOAD, PYTHONHOME, "
                       "PYTHONPATH) a non-Python host needs to run these FMUs")
    p.set_defaults(func=_cmd_host_env)

    p = sub.add_parser("convergence", help="co-simulation vs the monolithic reference at "
                       "communication steps 4, 2, 1, 0.5 ms (table and log-log plot)")
    p.add_argument("--out", default="results/convergence", help="folder (default %(default)s)")
    p.add_argument("--alpha", type=float, default=0.5, help="true damper efficiency "
                   "(default %(default)s)")
    p.add_argument("--mode", nargs="+", default=["ftc", "nominal"], choices=["ftc", "nominal"])
    p.add_argument("--fmus", default=None, help=FMUS_HELP)
    p.set_defaults(func=_cmd_convergence)

    p = sub.add_parser("docs", help="write docs/interfaces.md (the FMUs' variables, the "
                       "signal flow and the scenarios) from the code")
    p.add_argument("--out", default=None, help="folder (default: the repository's docs/)")
    p.set_defaults(func=_cmd_docs)

    p = sub.add_parser("plot", help="plot result CSVs against time, one subplot per unit")
    p.add_argument("csv", nargs="+", help="RESULT.csv (time, then instance.variable "
                   "columns); several are overlaid")
    p.add_argument("--vars", action="append", default=None, metavar="VAR[,VAR...]",
                   help="columns to plot: names or shell patterns ('plant.z*'), "
                   "comma-separated, repeatable; default: every column that varies (at "
                   "most 32)")
    p.add_argument("--out", default=None, help="PNG to write (default: the first CSV's "
                   "name with .png)")
    p.add_argument("--fmus", default=None, help="folder of FMUs whose modelDescription "
                   "gives the units (default: the build folder, if it exists; nothing is "
                   "built)")
    p.set_defaults(func=_cmd_plot)
    return parser


def _terminate(signum, frame) -> None:
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    """The command line; exit status 0, 1 (a one-line reason on stderr), 130 after Ctrl-C,
    143 after SIGTERM. SIGTERM is taken like Ctrl-C: FMUs freed, temporary files removed,
    results so far kept beside the complete ones."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    try:
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
        if args.command == "synthesize":
            return _synthesize(extra)
        if extra:
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
        return args.func(args)
    except SemiactiveFtcError as e:
        print(f"semiactive-ftc: {e}", file=sys.stderr)
        return _exit_code(e)
    except (ValueError, OSError) as e:
        print(f"semiactive-ftc: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    except Terminated:
        print("semiactive-ftc: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("semiactive-ftc: interrupted (Ctrl-C)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
