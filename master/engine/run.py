"""One run of a system, from the first FMU instance acquired to the last one freed.

A :class:`Run` owns what every master shares: the instances (new, or from a
:class:`~master.engine.slave.SlavePool`), the :class:`~master.engine.exchange.Network`
with its recorder, the metadata, and the signals. Used as a context manager around a
master's loop: Ctrl-C (SIGINT) and SIGTERM are deferred to the end of the current step
(an exception raised inside an FMU's Python code would become fmi2Fatal); whatever
happens every FMU is terminated and freed, and a failure raises one
:class:`~fmus.errors.MasterError` carrying the result recorded so far, marked
incomplete.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from fmpy.fmi1 import FMICallException

from fmus import provenance
from fmus.errors import MasterError

from .exchange import Network
from .fmi import Calls, CallsFactory
from .results import Result
from .slave import STATUS, LogSink, Slave, SlavePool, Terminated, stderr_sink
from .system import System

Progress = Callable[[float, float], None]  # (time done, run length) [s]


# The most communication steps a run may take: 1e9 steps are hours of wall time at the
# few microseconds a step of the cheapest system costs; more is a typing error.
MAX_STEPS = 10**9


def check_steps(start_time: float, stop_time: float, step: float) -> float:
    """The number of ``step`` s steps from ``start_time`` to ``stop_time`` (both checked
    first), refused above :data:`MAX_STEPS`."""
    check_times(start_time, stop_time)
    steps = (stop_time - start_time) / step
    if not steps <= MAX_STEPS:  # inf too
        raise MasterError(f"stop time {stop_time!r} s with communication step {step!r} s is "
                          f"{steps:.3g} steps: at most {MAX_STEPS:.0e}; choose a larger "
                          "step or an earlier stop time")
    return steps


def check_times(start_time: float, stop_time: float) -> None:
    """A finite stop time after the start time, else a :class:`MasterError`."""
    if not (math.isfinite(stop_time) and stop_time > start_time):
        raise MasterError(f"stop time {stop_time!r} s must be finite and > start time "
                          f"{start_time!r} s")


def defer_signals() -> tuple[list[int], Callable[[], None]]:
    """Take SIGINT and SIGTERM as flags checked between steps. Returns (the list the
    signal numbers are appended to, a function restoring the previous handlers)."""
    flags: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        return flags, lambda: None
    previous = {sig: signal.signal(sig, lambda s, _frame: flags.append(s))
                for sig in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return flags, restore


class Run:
    """The lifecycle of one run (module doc). ``algorithm`` and ``settings`` head the
    metadata; ``statistics``, if given, returns more of it whenever a result is made (the
    final one or the partial one of a failure)."""

    def __init__(self, system: System, algorithm: str, start_time: float, stop_time: float,
                 settings: dict[str, Any], *, sink: LogSink | None = None,
                 progress: Progress | None = None, pool: SlavePool | None = None,
                 stream: Callable[[np.ndarray], None] | None = None,
                 calls: CallsFactory | None = None,
                 statistics: Callable[[], dict[str, Any]] | None = None):
        self.system = system
        self.start_time, self.stop_time = start_time, stop_time
        self.meta: dict[str, Any] = {
            "system": system.name, "algorithm": algorithm, **settings,
            "start_time": start_time, "stop_time": stop_time, "complete": False,
            "error": None, "environment": provenance.environment().as_dict()}
        self.sink = sink or stderr_sink()
        self.progress = progress
        self._pool, self._stream, self._statistics = pool, stream, statistics
        self._calls = calls or Calls.of
        self.slaves: dict[str, Slave] = {}
        self.net: Network | None = None
        self.t = start_time  # the communication point reached
        self.current = ""  # the instance being acted on outside the exchange, if any

    def __enter__(self) -> Run:
        self._wall0 = time.perf_counter()
        self.interrupted, self._restore_signals = defer_signals()
        return self

    def connect(self, h_min: float, h_max: float, *, strict: bool = False,
                loops: bool = False, needs_state: bool = False) -> Network:
        """Acquire every instance and connect them. Refused: an algebraic loop unless
        ``loops``; with ``needs_state`` an FMU that cannot get and set its state
        (rollback); with ``strict`` communication steps in [h_min, h_max] outside the
        range an FMU declares its results validated for (else a warning in
        ``meta["warnings"]``; the FMU logs one too). From here on a failure carries the
        rows recorded so far."""
        for inst in self.system.instances:
            if inst.name in self.slaves:
                raise MasterError(f"instance name {inst.name!r} is used twice")
            self.current = inst.name
            slave = self.slaves[inst.name] = (
                self._pool.acquire(inst.name, inst.fmu, self.sink) if self._pool is not None
                else Slave(inst.name, inst.fmu, self.sink))
            if needs_state and not slave.md.coSimulation.canGetAndSetFMUstate:
                raise MasterError(f"instance {inst.name!r}: the FMU cannot get and set its "
                                  f"state; a step with rollback needs canGetAndSetFMUstate")
        self.current = ""
        net = Network(self.system, self.slaves,
                      {name: self._calls(s) for name, s in self.slaves.items()}, self._stream)
        net.refuse_loops(loops)
        self._check_steps(h_min, h_max, strict)
        self.net = net
        return net

    def _check_steps(self, h_min: float, h_max: float, strict: bool) -> None:
        for name, s in self.slaves.items():
            rng = s.valid_step
            if rng is None or (rng[0] * (1 - 1e-9) <= h_min and h_max <= rng[1] * (1 + 1e-9)):
                continue
            steps = f"{h_min:g} s" if h_min == h_max else f"{h_min:g} to {h_max:g} s"
            msg = (f"instance {name!r}: communication step {steps} is outside the range "
                   f"[{rng[0]:g}, {rng[1]:g}] s that {s.path.name} is validated for")
            if strict:
                raise MasterError(msg + " (--strict)")
            self.meta.setdefault("warnings", []).append(msg)

    def initialize(self) -> None:
        """setupExperiment, enterInitializationMode, the start values,
        exitInitializationMode; an FMI error is tagged with the instance that raised it."""
        name = ""
        try:
            for inst in self.system.instances:
                name = inst.name
                s = self.slaves[name]
                s.fmu.setupExperiment(startTime=self.start_time, stopTime=self.stop_time)
                s.fmu.enterInitializationMode()
                s.initialized = True
            for inst in self.system.instances:
                name = inst.name
                for var, value in inst.start_values.items():
                    self.slaves[name].set_value(var, value)
            for inst in self.system.instances:
                name = inst.name
                self.slaves[name].fmu.exitInitializationMode()
        except FMICallException as e:
            if getattr(e, "instance", None) is None:
                e.instance = name
            raise

    def reached(self, t: float) -> None:
        """The run is at the communication point ``t``: raise a deferred signal now
        (:class:`Terminated` for SIGTERM, KeyboardInterrupt for SIGINT)."""
        self.t = t
        if self.interrupted:
            raise Terminated() if self.interrupted[0] == signal.SIGTERM else KeyboardInterrupt()

    def report(self, t: float) -> None:
        """Progress at ``t``, if the caller asked for it."""
        if self.progress is not None:
            self.progress(t - self.start_time, self.stop_time - self.start_time)

    def __exit__(self, kind, e: BaseException | None, tb) -> bool:
        try:
            if e is None:
                self.meta["complete"] = True
            elif isinstance(e, Exception | KeyboardInterrupt):
                err = self._stopped(e)
                if err is not e:
                    raise err from (None if isinstance(e, FMICallException | KeyboardInterrupt)
                                    else e)
        finally:
            self._restore_signals()
            for s in self.slaves.values():
                if self._pool is not None:
                    self._pool.release(s)
                else:
                    s.free()
        return False

    def result(self) -> Result | None:
        """What was recorded, with the metadata (None if nothing could be connected)."""
        self.meta["wall_time"] = time.perf_counter() - self._wall0
        if self._statistics is not None:
            self.meta.update(self._statistics())
        if self.net is None:
            return None
        return self.net.recorder.result(self.meta)

    def _stopped(self, e: BaseException) -> MasterError:
        """The one MasterError a failed run raises (``e`` itself if it already is one),
        its message in ``meta["error"]`` and the result so far attached."""
        if isinstance(e, MasterError):
            self.meta["error"] = str(e)
            e.result = self.result()
            return e
        t, sig = self.t, None
        if isinstance(e, FMICallException):
            inst = getattr(e, "instance", None) or self.current
            detail = self.slaves[inst].last_error() if inst in self.slaves else ""
            msg = (f"instance {inst!r}: {e.function} returned "
                   f"{STATUS.get(e.status, e.status)} at t = {t:g} s"
                   + (f": {detail}" if detail else ""))
        elif isinstance(e, Terminated):
            msg, sig = f"terminated (SIGTERM) at t = {t:g} s", signal.SIGTERM
        elif isinstance(e, KeyboardInterrupt):
            msg, sig = f"interrupted by the user (Ctrl-C) at t = {t:g} s", signal.SIGINT
        else:
            where = f"instance {self.current!r} at " if self.current else "at "
            msg = f"{where}t = {t:g} s: {type(e).__name__}: {e}"
        self.meta["error"] = msg
        err = MasterError(msg, self.result())
        err.signal = sig
        return err
