"""Fixed-step co-simulation of a :class:`~master.system.System` with fmpy.

Algorithm (per communication step [t, t + h]):

* At every communication point the connections are propagated once in stepping order
  (so chains of direct feed-through resolve) and the signals are recorded.
* ``gauss-seidel``: instances in the system's order; each one first takes its inputs
  again from the *current* outputs of its sources (already at t + h for sources stepped
  before it in this step, still at t for the others), then steps.
* ``jacobi``: every instance steps with the inputs propagated at t.

Initialization: setupExperiment, enterInitializationMode, start values, exit, then the
first propagation and record at the start time. Every FMU is
terminated and freed whatever happens; on failure a :class:`MasterError` carries the
result recorded so far, marked incomplete.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time as _time
from collections.abc import Callable

import numpy as np
from fmpy.fmi1 import FMICallException

from .results import Result
from .slave import STATUS, LogSink, MasterError, Slave, stderr_sink
from .system import Connection, System

ALGORITHMS = ("gauss-seidel", "jacobi")

Progress = Callable[[float, float], None]


def text_progress(stream=sys.stderr, min_wall: float = 2.0) -> Progress:
    """A progress line on ``stream``, shown once a run has taken ``min_wall`` seconds."""
    t0 = _time.perf_counter()
    last = [0.0]

    def report(t: float, stop: float) -> None:
        now = _time.perf_counter() - t0
        if now < min_wall or now - last[0] < 0.5 and t < stop:
            return
        last[0] = now
        frac = t / stop if stop > 0 else 1.0
        end = "\n" if t >= stop else ("\r" if stream.isatty() else "\n")
        print(f"  t = {t:8.3f} s / {stop:g} s ({100 * frac:5.1f} %), {now:6.1f} s wall",
              end=end, file=stream, flush=True)
    return report


class _Link:
    """Inputs of one destination fed by one source instance: one get and one set."""

    def __init__(self, src: Slave, dst: Slave, pairs: list[tuple[str, str]]):
        self.src, self.dst = src, dst
        self.src_vr = []
        self.dst_vr = []
        for s_name, d_name in pairs:
            sv = src.variable(s_name, {"output"})
            dv = dst.variable(d_name, {"input"})
            if sv.type != "Real" or dv.type != "Real":
                raise MasterError(f"connection {src.name}.{s_name} -> {dst.name}.{d_name}: "
                                  f"only Real connections are supported "
                                  f"(types {sv.type} -> {dv.type})")
            self.src_vr.append(sv.valueReference)
            self.dst_vr.append(dv.valueReference)

    def read(self) -> list[float]:
        return self.src.fmu.getReal(self.src_vr)

    def write(self, values: list[float]) -> None:
        self.dst.fmu.setReal(self.dst_vr, values)


def _links(system: System, slaves: dict[str, Slave]) -> dict[str, list[_Link]]:
    """Connections grouped by destination, then by source."""
    grouped: dict[str, dict[str, list[tuple[str, str]]]] = {}
    fed: dict[str, str] = {}
    for c in system.connections:
        s_inst, s_var = Connection.split(c.src)
        d_inst, d_var = Connection.split(c.dst)
        for inst in (s_inst, d_inst):
            if inst not in slaves:
                raise MasterError(f"connection {c.src} -> {c.dst}: unknown instance {inst!r}")
        if c.dst in fed:
            raise MasterError(f"input {c.dst} is connected twice ({fed[c.dst]} and {c.src})")
        fed[c.dst] = c.src
        grouped.setdefault(d_inst, {}).setdefault(s_inst, []).append((s_var, d_var))
    return {d: [_Link(slaves[s], slaves[d], pairs) for s, pairs in by_src.items()]
            for d, by_src in grouped.items()}


class _Recorder:
    """Preallocated table of the recorded signals, one get per instance per row."""

    def __init__(self, refs: list[str], slaves: dict[str, Slave], rows: int):
        self.names = refs
        self.groups: list[tuple[Slave, list[int], list[int]]] = []
        by_inst: dict[str, tuple[list[int], list[int]]] = {}
        for col, ref in enumerate(refs):
            inst, var = Connection.split(ref)
            if inst not in slaves:
                raise MasterError(f"recorded signal {ref}: unknown instance {inst!r}")
            v = slaves[inst].variable(var)
            if v.type != "Real":
                raise MasterError(f"recorded signal {ref}: only Real signals are recorded")
            vrs, cols = by_inst.setdefault(inst, ([], []))
            vrs.append(v.valueReference)
            cols.append(col + 1)
        self.groups = [(slaves[i], vrs, cols) for i, (vrs, cols) in by_inst.items()]
        self.table = np.full((rows, len(refs) + 1), np.nan)
        self.n = 0

    def record(self, t: float) -> None:
        row = self.table[self.n]
        row[0] = t
        for slave, vrs, cols in self.groups:
            row[cols] = slave.fmu.getReal(vrs)
        self.n += 1

    def result(self, metadata: dict) -> Result:
        return Result.from_table(self.names, self.table[: self.n], metadata)


def simulate(system: System, stop_time: float, step: float, *, start_time: float = 0.0,
             algorithm: str = "gauss-seidel", sink: LogSink | None = None,
             progress: Progress | None = None, output_interval: float | None = None) -> Result:
    """Run ``system`` from ``start_time`` to ``stop_time`` with communication step ``step``;
    record every ``output_interval`` (a multiple of the step; default: every step)."""
    if algorithm not in ALGORITHMS:
        raise MasterError(f"algorithm {algorithm!r} is not known; choose one of {ALGORITHMS}")
    if not (math.isfinite(step) and step > 0.0):
        raise MasterError(f"communication step {step!r} s is not allowed: must be finite, > 0")
    if not (math.isfinite(stop_time) and stop_time > start_time):
        raise MasterError(f"stop time {stop_time!r} s must be finite and > start time "
                          f"{start_time!r} s")
    n_steps = max(1, round((stop_time - start_time) / step))
    if abs(start_time + n_steps * step - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
        raise MasterError(f"stop time {stop_time} s is not a whole number of {step} s steps "
                          f"from {start_time} s")
    every = 1
    if output_interval is not None:
        every = round(output_interval / step)
        if every < 1 or abs(every * step - output_interval) > 1e-9 * output_interval:
            raise MasterError(f"output interval {output_interval} s is not a whole number of "
                              f"{step} s steps")
    sink = sink or stderr_sink()
    meta = {"system": system.name, "algorithm": algorithm, "step": step,
            "output_interval": every * step,
            "start_time": start_time, "stop_time": stop_time, "complete": False,
            "error": None}
    slaves: dict[str, Slave] = {}
    recorder: _Recorder | None = None
    t = start_time
    current = ""
    wall0 = _time.perf_counter()
    # Ctrl-C is deferred to the end of the current step: a KeyboardInterrupt raised
    # inside an FMU's Python code would turn into fmi2Fatal.
    interrupted = []
    previous_handler = None
    if threading.current_thread() is threading.main_thread():
        previous_handler = signal.signal(signal.SIGINT, lambda *_: interrupted.append(True))
    try:
        for inst in system.instances:
            if inst.name in slaves:
                raise MasterError(f"instance name {inst.name!r} is used twice")
            current = inst.name
            slaves[inst.name] = Slave(inst.name, inst.fmu, sink)
        links = _links(system, slaves)
        recorder = _Recorder(system.recorded(), slaves, n_steps // every + 2)
        order = [slaves[i.name] for i in system.instances]

        for s in order:
            current = s.name
            s.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
            s.fmu.enterInitializationMode()
            s.initialized = True
        for inst in system.instances:
            current = inst.name
            for name, value in inst.start_values.items():
                slaves[inst.name].set_value(name, value)
        for s in order:
            current = s.name
            s.fmu.exitInitializationMode()
        plan = [(s, links.get(s.name, ())) for s in order]
        jacobi = algorithm == "jacobi"
        driven = []
        for ref, f in system.signals.items():
            inst, var = Connection.split(ref)
            if inst not in slaves:
                raise MasterError(f"driven signal {ref}: unknown instance {inst!r}")
            v = slaves[inst].variable(var, {"input"})
            driven.append((slaves[inst], [v.valueReference], f))

        def propagate() -> None:
            # Inputs at the communication point, in stepping order, so that chains of
            # direct feed-through resolve and every recorded output is consistent.
            nonlocal current
            for s, vr, f in driven:
                current = s.name
                s.fmu.setReal(vr, [float(f(t))])
            for s, ls in plan:
                current = s.name
                for link in ls:
                    link.write(link.read())

        propagate()
        recorder.record(t)
        for k in range(n_steps):
            for s, ls in plan:
                current = s.name
                if not jacobi:  # sources stepped earlier in this step are at t + h
                    for link in ls:
                        link.write(link.read())
                s.fmu.doStep(t, step)
            t = start_time + (k + 1) * step
            if interrupted:
                raise KeyboardInterrupt
            propagate()
            if (k + 1) % every == 0 or k + 1 == n_steps:
                recorder.record(t)
            if progress is not None:
                progress(t - start_time, stop_time - start_time)
        meta["complete"] = True
    except FMICallException as e:
        detail = slaves[current].last_error() if current in slaves else ""
        msg = (f"instance {current!r}: {e.function} returned "
               f"{STATUS.get(e.status, e.status)} at t = {t:g} s"
               + (f": {detail}" if detail else ""))
        meta["error"] = msg
        raise MasterError(msg, _partial(recorder, meta, wall0)) from None
    except MasterError as e:
        meta["error"] = str(e)
        e.result = _partial(recorder, meta, wall0)
        raise
    except KeyboardInterrupt:
        msg = f"interrupted by the user at t = {t:g} s"
        meta["error"] = msg
        raise MasterError(msg, _partial(recorder, meta, wall0)) from None
    except Exception as e:
        msg = f"instance {current!r} at t = {t:g} s: {type(e).__name__}: {e}"
        meta["error"] = msg
        raise MasterError(msg, _partial(recorder, meta, wall0)) from e
    finally:
        if previous_handler is not None:
            signal.signal(signal.SIGINT, previous_handler)
        for s in slaves.values():
            s.free()
    meta["wall_time"] = _time.perf_counter() - wall0
    return recorder.result(meta)


def _partial(recorder: _Recorder | None, meta: dict, wall0: float) -> Result | None:
    meta["wall_time"] = _time.perf_counter() - wall0
    return recorder.result(meta) if recorder is not None else None
