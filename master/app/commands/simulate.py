"""``semiactive-ftc simulate``: any SSP system with the fmpy master, streamed to a CSV."""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from fmus.errors import MasterError, OutputError, SspError

from .. import options


def register(sub: argparse._SubParsersAction) -> None:
    from ...engine.cosim import SCHEMES

    p = sub.add_parser("simulate", help="run any SSP system with the fmpy master")
    p.add_argument("system", help="SYSTEM.ssp (or .ssd, or an unpacked SSP folder)")
    p.add_argument("--step", type=options.seconds, default=None, help="communication step in s "
                   "(default: the file's, else 1 ms)")
    p.add_argument("--stop", type=options.seconds, default=None, help="stop time in s (default: "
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
    options.add_iterate_loops(p)
    options.add_strict(p)
    p.add_argument("--max-archive-mb", type=float, default=512.0, metavar="MB",
                   help="refuse an archive that unpacks to more (default %(default)g MiB)")
    p.add_argument("--max-archive-entries", type=int, default=10000, metavar="N",
                   help="refuse an archive with more entries (default %(default)s)")
    options.add_quiet(p)
    p.set_defaults(func=run)


def _outputs(path: Path, out: Path) -> Path:
    """Check the result CSV and its metadata can be written; the path of a partial run's."""
    from ...engine import results
    from ...interop import ssp

    if out.suffix.lower() != ".csv":
        raise OutputError(f"--out {out}: the result is a CSV (NAME.csv; its "
                          "metadata goes to NAME.json beside it)")
    partial = results.incomplete_path(out)
    inputs = [path] + ([path / ssp.SSD_NAME] if path.is_dir() else [])
    results.check_outputs([out, out.with_suffix(".json"), partial,
                           partial.with_suffix(".json")], inputs)
    results.check_writable(out.parent)
    return partial


def run(args: argparse.Namespace) -> int:
    from ...engine import results
    from ...engine.cosim import simulate
    from ...engine.slave import stderr_sink
    from ...interop import ssp
    from ..progress import run_progress

    path = Path(args.system)
    out = Path(args.out) if args.out else path.with_suffix(".csv")
    partial = _outputs(path, out)
    work = Path(tempfile.mkdtemp(prefix="ssp_run_"))
    stream = None
    try:
        try:
            system, exp = ssp.read(path, work, limits=ssp.Limits(
                max_bytes=int(args.max_archive_mb * 2**20),
                max_entries=args.max_archive_entries))
        except SspError as e:
            msg = str(e) if str(path) in str(e) else f"{path}: {e}"  # the name once
            raise SspError(msg) from None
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
            raise MasterError(f"{e} ({kept}; {out} is unchanged)", e.result,
                              e.signal) from None
        stream.commit(res)
        stream = None
    finally:
        if stream is not None:
            stream.discard()
        shutil.rmtree(work, ignore_errors=True)
    print(f"results in {out} (metadata in {out.with_suffix('.json')})")
    return 0
