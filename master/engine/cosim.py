"""Fixed-step co-simulation of a :class:`~master.engine.system.System` with fmpy.

Algorithm (per communication step [t, t + h]):

* At every communication point the connections are propagated once in stepping order
  (so chains of direct feed-through resolve) and the signals are recorded.
* ``gauss-seidel``: instances in the system's order; each one first takes its inputs
  again from the *current* outputs of its sources (already at t + h for sources stepped
  before it in this step, still at t for the others), then steps.
* ``jacobi``: every instance steps with the inputs propagated at t.
* ``omsimulator``: OMSimulator's fixed-step scheme: every instance steps with the inputs
  propagated at t (as Jacobi), but the propagation runs in dependency order (a destination
  after every source whose connected output has direct feed-through), so such an output is
  read again after its own inputs were set (the controller's F_req from the plant's new
  state), where Jacobi, in stepping order, transfers the value computed from the previous
  inputs.

The run's lifecycle (instances, initialisation, signals, failure) is
:class:`~master.engine.run.Run`'s, the exchange :mod:`master.engine.exchange`'s; from the
fourth step on the steps are replayed as straight code (:mod:`master.engine.program`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fmus.errors import MasterError

from .exchange import Network
from .fmi import CallsFactory
from .order import describe_loops
from .program import StepFn, StepProgram
from .results import Result
from .run import Progress, Run, check_steps
from .slave import LogSink, SlavePool
from .system import System

ALGORITHMS = ("gauss-seidel", "jacobi")
# every fixed-step scheme of simulate(); ALGORITHMS are those the adaptive master wraps
SCHEMES = (*ALGORITHMS, "omsimulator")
__all__ = ["ALGORITHMS", "SCHEMES", "Progress", "simulate"]


@dataclass(frozen=True)
class Grid:
    """The communication points ``start + k step``, k = 0..steps; a row every ``every``
    steps and at the end."""

    start: float
    step: float
    steps: int
    every: int

    @classmethod
    def of(cls, start_time: float, stop_time: float, step: float,
           output_interval: float | None) -> Grid:
        """Checked: a positive step, a whole number of steps, an output interval that is
        a whole number of steps."""
        if not (math.isfinite(step) and step > 0.0):
            raise MasterError(f"communication step {step!r} s is not allowed: must be "
                              "finite, > 0")
        n = max(1, round(check_steps(start_time, stop_time, step)))
        if abs(start_time + n * step - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
            raise MasterError(f"stop time {stop_time} s is not a whole number of {step} s "
                              f"steps from {start_time} s")
        every = 1
        if output_interval is not None:
            every = round(output_interval / step)
            if every < 1 or abs(every * step - output_interval) > 1e-9 * output_interval:
                raise MasterError(f"output interval {output_interval} s is not a whole "
                                  f"number of {step} s steps")
        return cls(start_time, step, n, every)


def simulate(system: System, stop_time: float, step: float, *, start_time: float = 0.0,
             algorithm: str = "gauss-seidel", sink: LogSink | None = None,
             progress: Progress | None = None, output_interval: float | None = None,
             pool: SlavePool | None = None, loop_iterations: int = 0,
             loop_tol: float = 1e-10,
             stream: Callable[[np.ndarray], None] | None = None,
             strict: bool = False, calls: CallsFactory | None = None,
             compile_steps: bool = True) -> Result:
    """Run ``system`` from ``start_time`` to ``stop_time`` with communication step ``step``;
    record every ``output_interval`` (a multiple of the step; default: every step). With a
    ``pool`` the instances come from it (fmi2Reset) and go back to it afterwards.

    A system with an algebraic loop is refused unless ``loop_iterations`` > 0: the
    connections are then iterated at every communication point until they change by at
    most ``loop_tol``. With a ``stream`` the recorded rows go to it chunk by chunk (the
    returned result holds only the rows not streamed yet). A step outside the range an
    FMU declares validated is a warning in the log and the metadata, an error with
    ``strict``. ``calls``: how the instances' per-step functions are called
    (:mod:`master.engine.fmi`; default the FMU libraries'). ``compile_steps=False`` runs
    every step through the exchange (the same results, slower)."""
    if algorithm not in SCHEMES:
        raise MasterError(f"algorithm {algorithm!r} is not known; choose one of {SCHEMES}")
    grid = Grid.of(start_time, stop_time, step, output_interval)
    run = Run(system, algorithm, start_time, stop_time,
              {"step": step, "output_interval": grid.every * step}, sink=sink,
              progress=progress, pool=pool, stream=stream, calls=calls)
    with run:
        net = run.connect(step, step, strict=strict, loops=loop_iterations > 0)
        if algorithm == "omsimulator":
            net.propagation = net.dependency_order()
        run.initialize()
        _step(run, net, grid, algorithm == "gauss-seidel", compile_steps,
              loop_iterations, loop_tol)
    return run.result()


def _step(run: Run, net: Network, grid: Grid, gauss_seidel: bool, compile_steps: bool,
          loop_iterations: int, loop_tol: float) -> None:
    """The loop: every step of ``grid``, the first three through the exchange."""
    propagate = net.propagate
    if net.loops:
        run.meta["loop_iterations"] = loop_iterations
        run.meta["algebraic_loops"] = describe_loops(net.loops)

        def propagate(t: float) -> None:
            net.settle(t, loop_iterations, loop_tol)
    record, plan = net.recorder.record, net.plan

    def advance(t: float, h: float, t_next: float) -> None:
        for port, inputs in plan:
            # Gauss-Seidel: sources stepped earlier in this step are at t + h
            if gauss_seidel and inputs is not None:
                inputs.update()
            port.step(t, h)

    def finish(t: float, h: float, t_next: float) -> None:
        propagate(t_next)
        record(t_next)

    def steps(ks: range, advance: StepFn, finish: StepFn) -> None:
        start, h, n, every = grid.start, grid.step, grid.steps, grid.every
        t = run.t
        for k in ks:
            t_next = start + (k + 1) * h
            advance(t, h, t_next)
            run.reached(t_next)
            if every == 1 or (k + 1) % every == 0 or k + 1 == n:
                finish(t, h, t_next)
            else:
                propagate(t_next)
            run.report(t_next)
            t = t_next

    propagate(grid.start)
    record(grid.start)
    loop0 = time.perf_counter()
    done = 0
    if compile_steps and grid.every == 1 and not net.loops and grid.steps >= 3:
        program = StepProgram(net)
        steps(range(1), advance, finish)
        steps(range(1, 3), program.recorded(advance), program.recorded(finish))
        advance, finish = program.compiled(advance, finish)
        if program.calls_per_step is not None:
            run.meta["fmi_calls_per_step"] = program.calls_per_step
        done = 3
    steps(range(done, grid.steps), advance, finish)
    run.meta["stepping_time"] = time.perf_counter() - loop0  # the loop alone
