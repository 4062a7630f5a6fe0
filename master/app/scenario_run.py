"""Every run of a scenario co-simulated into one result set: a CSV per run,
``metrics.json``, ``metrics.md`` and the scenario's figures, put in place of the results
folder as a whole (``semiactive-ftc run``)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from fmus import metrics
from fmus.errors import MasterError

from ..engine import results
from ..engine.cosim import simulate
from ..engine.slave import SlavePool, stderr_sink
from ..engine.system import System
from ..scenarios import STEP, STOP_TIME, Run
from .progress import run_progress

ADAPTIVE_H_MIN, ADAPTIVE_H_MAX = 1.25e-4, 6.4e-2  # simulate_adaptive's defaults [s]


@dataclass(frozen=True)
class RunOptions:
    """How each run is co-simulated (the options of ``semiactive-ftc run``)."""

    step: float = STEP  # communication step, the adaptive master's first step [s]
    stop: float | None = None  # None: the run's own stop time, else STOP_TIME [s]
    algorithm: str = "gauss-seidel"  # a fixed-step scheme of SCHEMES, or "adaptive"
    order: str = "declared"  # stepping order: the scenario's, or "derived"
    rtol: float | None = None  # adaptive only, as the next three
    atol: float | dict[str, float] | None = None  # one value, or per input ("*": the rest)
    h_min: float | None = None
    h_max: float | None = None
    iterate_loops: int = 0
    strict: bool = False
    quiet: bool = False


def inputs(system: System) -> set[str]:
    """The inputs a tolerance can be given for: connected or driven by a signal."""
    return {c.dst for c in system.connections} | set(system.signals)


def simulate_run(run: Run, opts: RunOptions, stop: float, progress=None,
                 pool: SlavePool | None = None) -> results.Result:
    """One run with the chosen algorithm and stepping order."""
    system = run.system
    if opts.order == "derived":
        from ..engine.order import ordered

        system = ordered(system)
    order = [i.name for i in system.instances]
    if opts.algorithm == "adaptive":
        from ..engine.adaptive import simulate_adaptive

        kw: dict = {k: v for k, v in (("rtol", opts.rtol), ("h_min", opts.h_min),
                                      ("h_max", opts.h_max), ("atol", opts.atol))
                    if v is not None}
        if isinstance(kw.get("atol"), dict):  # per input: those of this run's system
            known = inputs(system)
            kw["atol"] = {k: v for k, v in kw["atol"].items() if k == "*" or k in known}
        h_min = kw.get("h_min", ADAPTIVE_H_MIN)
        h_max = kw.get("h_max", ADAPTIVE_H_MAX)
        kw["h0"] = min(max(opts.step, h_min), h_max)
        res = simulate_adaptive(system, stop, sink=stderr_sink(), progress=progress,
                                strict=opts.strict, **kw)
    else:
        res = simulate(system, stop, opts.step, algorithm=opts.algorithm, sink=stderr_sink(),
                       progress=progress, output_interval=run.extra.get("output_interval"),
                       pool=pool, loop_iterations=opts.iterate_loops, strict=opts.strict)
    res.metadata["order"] = opts.order
    res.metadata["stepping_order"] = order
    return res


def setup(scenario: str, runs: list[Run], opts: RunOptions, given: tuple[str, ...] = (),
          command: str = "") -> metrics.ScenarioSetup:
    """What the result set is computed from, read from the runs after every ``--set``."""
    from ..scenarios import labels

    options = {"algorithm": opts.algorithm, "order": opts.order, "step": opts.step,
               "stop": opts.stop, "rtol": opts.rtol, "atol": opts.atol, "h_min": opts.h_min,
               "h_max": opts.h_max}
    return metrics.ScenarioSetup(
        scenario, runs[0].config if runs else "paper", command,
        {k: v for k, v in options.items() if v is not None}, tuple(given),
        {r.name: metrics.RunSetup(r.label, labels.non_defaults(r.system), dict(r.overrides))
         for r in runs})


def _describe(res: results.Result, scenario: str, run: Run,
              s: metrics.ScenarioSetup) -> None:
    """The run's JSON says what it was: scenario, configuration, label, start values
    differing from the FMUs' defaults, the overrides applied and those given."""
    own = s.runs[run.name]
    res.metadata.update(scenario=scenario, run=run.name, configuration=s.configuration,
                        label=own.label, start_values=own.start_values,
                        overrides=own.overrides, overrides_given=list(s.overrides),
                        command=s.command)


def _write_tables(folder: Path, scenario: str, table: dict[str, dict],
                  s: metrics.ScenarioSetup | None = None) -> None:
    results.atomic_write(folder / "metrics.json", metrics.table_json(scenario, table, s))
    results.atomic_write(folder / "metrics.md", metrics.table_markdown(table, s))


def run_scenario(scenario: str, runs: list[Run], out: Path, opts: RunOptions,
                 pool: SlavePool | None = None,
                 about: metrics.ScenarioSetup | None = None) -> list[str]:
    """Every run into one result set; the names of the files written into ``out``.
    ``about``: what is run (default: :func:`setup` of the runs, no overrides given).

    ``out`` is replaced as a whole when all runs and figures are done, or left alone: a
    failed run raises :class:`MasterError` saying where the partial set is
    (``out.incomplete``), marked incomplete."""
    from ..engine.adaptive import summary
    from . import figures

    about = about or setup(scenario, runs, opts)
    rs = results.ResultSet(out)  # lock, staging folder: an unwritable out fails now
    try:
        table: dict[str, dict] = {}
        done = []
        for run in runs:
            if not opts.quiet:
                print(f"running {run.name} ({run.label}) ...", file=sys.stderr)
            progress = run_progress(run.name, opts.quiet)
            stop = opts.stop if opts.stop is not None else run.extra.get("stop", STOP_TIME)
            try:
                res = simulate_run(run, opts, stop, progress, pool)
                if opts.algorithm == "adaptive" and not opts.quiet:
                    print(f"  {summary(res)}", file=sys.stderr)
            except MasterError as e:
                if e.result is not None:
                    _describe(e.result, scenario, run, about)
                raise _failed(run, e, rs, out, scenario, table, about) from None
            _describe(res, scenario, run, about)
            results.write(res, rs.path(f"{run.name}.csv"))
            alpha = run.alpha
            table[run.name] = metrics.run_metrics(res, None if alpha != alpha else alpha)
            done.append((run, res))
        _write_tables(rs.staging, scenario, table, about)
        pngs = figures.scenario_figures(scenario, done, rs.staging)
        rs.commit()
    finally:
        if not rs.closed:  # interrupted outside a run (figures, writing)
            rs.abandon()
    return ([f"{r.name}.csv" for r, _ in done] + ["metrics.json", "metrics.md"]
            + [p.name for p in pngs])


def _failed(run: Run, e: MasterError, rs: results.ResultSet, out: Path, scenario: str,
            table: dict[str, dict], about: metrics.ScenarioSetup) -> MasterError:
    """Keep what the runs so far recorded (``out.incomplete``); the error to raise."""
    if e.result is not None:
        results.write(e.result, rs.path(f"{run.name}.csv"))
    if table:
        _write_tables(rs.staging, scenario, table, about)
    where = rs.abandon()
    kept = f"results so far, marked incomplete, in {where}; " if where else "nothing was written; "
    return MasterError(f"run {run.name} failed: {e} ({kept}{out} is unchanged)", e.result,
                       e.signal)
