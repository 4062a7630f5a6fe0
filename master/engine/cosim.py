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

Exchange (the lean loop, :class:`_Network`): value references and ctypes buffers are built
once and ``fmi2GetReal`` / ``fmi2SetReal`` called directly. Each instance is read in one
call per change (a step, a set of its inputs, a restored state; after a set only its
outputs with declared direct feed-through), and links and recorder share what was read;
each destination gets all its connected inputs in one ``fmi2SetReal``, issued only when
one of its sources changed. The values exchanged are exactly those of reading and writing
every connection every time (tested bit for bit).

Initialization: setupExperiment, enterInitializationMode, start values, exit, then the
first propagation and record at the start time. Every FMU is
terminated and freed whatever happens; on failure a :class:`MasterError` carries the
result recorded so far, marked incomplete.
"""

from __future__ import annotations

import ctypes
import math
import signal
import threading
import time as _time
from collections.abc import Callable

import numpy as np
from fmpy.fmi1 import FMICallException

from fmus import provenance
from fmus.errors import MasterError

from .order import algebraic_loops, describe_loops, feedthrough_of
from .program import Functions, Trace, compile_step, fmi_error
from .results import Result
from .slave import STATUS, LogSink, Slave, SlavePool, Terminated, stderr_sink
from .system import Connection, System

ALGORITHMS = ("gauss-seidel", "jacobi")
# every fixed-step scheme of simulate(); ALGORITHMS are those the adaptive master wraps
SCHEMES = (*ALGORITHMS, "omsimulator")

Progress = Callable[[float, float], None]


class _Port:
    """Direct ctypes access to one instance's Real variables.

    ``fmi2GetReal`` / ``fmi2SetReal`` are called directly with value-reference arrays and
    buffers built once (no fmpy wrapper, no per-call list or array); status codes are
    checked here and raise fmpy's :class:`FMICallException` as fmpy would. Every Real the
    master reads from the instance (for links and recorder) sits in one buffer, fetched in
    one call and shared. It is fetched again only when it may have changed, from two
    counters: ``state_version`` (a step or a restored state: every output may change) and
    ``version`` (also every set: outputs that the FMU declares with direct feed-through,
    or without declared dependencies, may change). The buffer holds the state-only outputs
    first (``ModelStructure``: no input among their dependencies), then the others, so
    after a set only the second part is fetched again.
    """

    def __init__(self, slave: Slave, tracer: _Tracer):
        self.slave = slave
        self.name = slave.name
        self.fmu = slave.fmu
        self.functions = Functions(slave.fmu, slave.unzipdir)
        self.tracer = tracer
        self.version = 0
        self.state_version = 0
        self._read = (-1, -1)  # (state_version, version) of the buffer
        self._vrs: dict[int, None] = {}
        self.index: dict[int, int] = {}
        inputs = {v.valueReference for v in slave.md.modelVariables
                  if v.causality == "input"}
        self._state_only: set[int] = set()
        for out in slave.md.outputs:
            deps = out.dependencies
            if (not inputs if deps is None else
                    not any(d.valueReference in inputs for d in deps)):
                self._state_only.add(out.variable.valueReference)
        self.out = None
        self.offset = 0

    def need(self, vr: int) -> None:
        self._vrs.setdefault(vr, None)

    def direct(self, vr: int) -> bool:
        """True if a set may change ``vr`` (feed-through, undeclared, or not an output)."""
        return vr not in self._state_only

    @property
    def size(self) -> int:
        return len(self._vrs)

    def freeze(self, buffer, offset: int) -> None:
        """Value references in their final order; the output buffer is ``buffer``'s
        entries from ``offset`` (every port's outputs in one array, for the recorder)."""
        first = [vr for vr in self._vrs if not self.direct(vr)]
        rest = [vr for vr in self._vrs if self.direct(vr)]
        order = first + rest
        self.index = {vr: i for i, vr in enumerate(order)}
        n = len(order)
        self.offset = offset
        self.out = (ctypes.c_double * max(n, 1)).from_buffer(buffer, 8 * offset)
        self._all_vr = (ctypes.c_uint * max(n, 1))(*order)
        self._n_all = n
        self._n_direct = len(rest)
        self._direct_vr = (ctypes.c_uint * max(len(rest), 1))(*rest)
        self._direct_out = (ctypes.c_double * len(rest)).from_buffer(
            buffer, 8 * (offset + len(first))) if rest else None
        self._get = self.functions.get
        self._set = self.functions.set
        self._c = self.functions.component

    def read(self):
        """The output buffer, up to date (fetched again only what may have changed)."""
        seen_state, seen = self._read
        if seen_state != self.state_version:
            if self._n_all:
                self._call("get", self._get, self._all_vr, self._n_all, self.out)
        elif seen != self.version:
            if self._n_direct:
                self._call("get", self._get, self._direct_vr, self._n_direct,
                           self._direct_out)
        else:
            return self.out
        self._read = (self.state_version, self.version)
        return self.out

    def set(self, vr_array, n: int, values) -> None:
        self.version += 1
        self._call("set", self._set, vr_array, n, values)

    def _call(self, kind: str, fn, vr_array, n: int, values) -> None:
        op = (kind, self, vr_array, n, values)
        trace = self.tracer.trace
        if trace is not None:
            trace.add(*op)
        status = fn(self._c, vr_array, n, values)
        if status > 1:
            fmi_error(op, status)

    def step(self, t: float, h: float) -> None:
        self.version += 1
        self.state_version += 1
        trace = self.tracer.trace
        if trace is not None:
            trace.add("step", self)
        fn = self.functions.do_step()
        if fn is None:  # fmpy's doStep (replaced by a test)
            try:
                self.fmu.doStep(t, h)
            except FMICallException as e:
                e.instance = self.name
                raise
            return
        status = fn(self._c, t, h, 1)
        if status > 1:
            fmi_error(("step", self), status)

    def touch(self) -> None:
        """The instance changed as a whole (its FMU state was restored)."""
        self.version += 1
        self.state_version += 1


class _Tracer:
    """Where the ports and the exchange write the calls they make (None: nowhere)."""

    trace: Trace | None = None


class _Inputs:
    """Every connected Real input of one destination: one ``fmi2SetReal`` for all of them,
    issued only when one of its sources may have changed what it sends since the last one
    (setting again the values an input already holds would change nothing)."""

    def __init__(self, dst: _Port, buffer, offset: int):
        self.dst = dst
        self._pending: list[tuple[_Port, list[tuple[int, int]]]] = []
        self.sources: list[list] = []  # [port, [(src index, buffer index)], seen, direct]
        self.vrs: list[int] = []
        self.names: list[str] = []
        self.buffer, self.offset = buffer, offset

    def add(self, src: _Port, pairs: list[tuple[int, int, str]]) -> None:
        links = []
        for s_vr, d_vr, d_name in pairs:
            src.need(s_vr)
            links.append((s_vr, self.offset + len(self.vrs)))
            self.vrs.append(d_vr)
            self.names.append(d_name)
        self._pending.append((src, links))

    def freeze(self) -> None:
        """After the ports' freeze: buffer positions and which counter each source uses."""
        for src, links in self._pending:
            direct = any(src.direct(vr) for vr, _ in links)
            self.sources.append([src, [(src.index[vr], j) for vr, j in links], -1, direct])
        self._vr = (ctypes.c_uint * max(len(self.vrs), 1))(*self.vrs)
        self._n = len(self.vrs)
        self._ptr = (ctypes.c_double * max(self._n, 1)).from_buffer(self.buffer,
                                                                    8 * self.offset)

    def invalidate(self) -> None:
        for entry in self.sources:
            entry[2] = -1

    def update(self) -> None:
        buf = self.buffer
        changed = False
        trace = self.dst.tracer.trace
        for entry in self.sources:
            src = entry[0]
            version = src.version if entry[3] else src.state_version
            if version != entry[2]:
                out = src.read()
                for i, j in entry[1]:
                    buf[j] = out[i]
                    if trace is not None:
                        trace.add("copy", buf, j, out, i)
                entry[2] = version
                changed = True
        if changed:
            self.dst.set(self._vr, self._n, self._ptr)


class _Network:
    """The connections of a system over :class:`_Port` s: per destination one
    :class:`_Inputs`, in stepping order, all input values in one buffer (links in plan
    order, then the driven signals), and the recorder."""

    def __init__(self, system: System, slaves: dict[str, Slave],
                 stream: Callable[[np.ndarray], None] | None = None):
        self.tracer = _Tracer()
        self.ports = {name: _Port(s, self.tracer) for name, s in slaves.items()}
        grouped: dict[str, dict[str, list[tuple[int, int, str]]]] = {}
        fed: dict[str, str] = {}
        for c in system.connections:
            s_inst, s_var = Connection.split(c.src)
            d_inst, d_var = Connection.split(c.dst)
            for inst in (s_inst, d_inst):
                if inst not in slaves:
                    raise MasterError(f"connection {c.src} -> {c.dst}: unknown instance "
                                      f"{inst!r}")
            if c.dst in fed:
                raise MasterError(f"input {c.dst} is connected twice ({fed[c.dst]} and "
                                  f"{c.src})")
            fed[c.dst] = c.src
            sv = slaves[s_inst].variable(s_var, {"output"})
            dv = slaves[d_inst].variable(d_var, {"input"})
            if sv.type != "Real" or dv.type != "Real":
                raise MasterError(f"connection {c.src} -> {c.dst}: only Real connections "
                                  f"are supported (types {sv.type} -> {dv.type})")
            grouped.setdefault(d_inst, {}).setdefault(s_inst, []).append(
                (sv.valueReference, dv.valueReference, c.dst))
        driven = []
        for ref, f in system.signals.items():
            inst, var = Connection.split(ref)
            if inst not in slaves:
                raise MasterError(f"driven signal {ref}: unknown instance {inst!r}")
            v = slaves[inst].variable(var, {"input"})
            driven.append((inst, v.valueReference, f, ref))
        n_links = sum(len(p) for by_src in grouped.values() for p in by_src.values())
        self.values = (ctypes.c_double * max(n_links + len(driven), 1))()
        self.n_values = n_links + len(driven)
        self.plan: list[tuple[_Port, _Inputs | None]] = []
        offset = 0
        for inst in system.instances:
            port = self.ports[inst.name]
            by_src = grouped.get(inst.name)
            inputs = None
            if by_src:
                inputs = _Inputs(port, self.values, offset)
                for s_inst, pairs in by_src.items():
                    inputs.add(self.ports[s_inst], pairs)
                offset += len(inputs.vrs)
            self.plan.append((port, inputs))
        self.inputs = [i for _, i in self.plan if i is not None]
        self.propagation = self.inputs  # the order of propagate(); see dependency_order()
        self.input_names = [n for i in self.inputs for n in i.names] + [d[3] for d in driven]
        by_port = {p.name: i for p, i in self.plan if i is not None}
        self.driven = []
        for k, (inst, vr, f, _) in enumerate(driven):
            value = (ctypes.c_double * 1).from_buffer(self.values, 8 * (offset + k))
            self.driven.append((self.ports[inst], (ctypes.c_uint * 1)(vr), value, offset + k,
                                f, by_port.get(inst)))
        self.recorder = _Recorder(system.recorded(), slaves, self.ports, self.tracer, stream)
        self.loops = algebraic_loops(system.connections,
                                     {n: feedthrough_of(s.md)[0] for n, s in slaves.items()})
        # every port's outputs in one buffer, so that the recorder copies a row at once
        self.n_outputs = sum(port.size for port in self.ports.values())
        self.outputs = (ctypes.c_double * max(self.n_outputs, 1))()
        offset = 0
        for port in self.ports.values():
            port.freeze(self.outputs, offset)
            offset += port.size
        for i in self.inputs:
            i.freeze()
        self.recorder.freeze(self.outputs, self.n_outputs)

    def propagate(self, t: float) -> None:
        """Inputs at the communication point ``t``, in stepping order, so that chains of
        direct feed-through resolve and every recorded output is consistent."""
        values = self.values
        trace = self.tracer.trace
        for port, vr, ptr, k, f, inputs in self.driven:
            values[k] = float(f(t))
            if trace is not None:
                trace.add("drive", values, k, f)
            port.set(vr, 1, ptr)
            if inputs is not None:  # a link into the same input must be written again
                inputs.invalidate()
        for i in self.propagation:
            i.update()

    def settle(self, t: float, iterations: int, tol: float) -> float:
        """:meth:`propagate` repeated until no connected input changes by more than
        ``tol`` (relative to 1 + |value|), at most ``iterations`` times: a fixed-point
        (Gauss-Seidel) iteration of the algebraic loops at ``t``. Returns the last
        change; a :class:`MasterError` if the iteration did not converge."""
        self.propagate(t)
        n = self.n_values
        if n == 0:
            return 0.0
        last = np.frombuffer(self.values, count=n).copy()
        change = math.inf
        for _ in range(iterations):
            self.propagate(t)
            now = np.frombuffer(self.values, count=n)
            change = float(np.max(np.abs(now - last) / (1.0 + np.abs(last))))
            if change <= tol:
                return change
            last = now.copy()
        raise MasterError(f"algebraic loop did not converge at t = {t:g} s: inputs still "
                          f"change by {change:.3g} (relative) after {iterations} iterations")

    def refuse_loops(self, allowed: bool) -> None:
        """A clear error naming every algebraic loop, unless ``allowed``."""
        if self.loops and not allowed:
            raise MasterError(
                f"algebraic loop (direct feed-through all around): {describe_loops(self.loops)}"
                "; a fixed-step master would run it with inputs that disagree with their "
                "sources. Break the loop (an FMU without direct feed-through in it) or let "
                "the master iterate it at every communication point (--iterate-loops N)")

    def dependency_order(self) -> list[_Inputs]:
        """The destinations in dependency order (OMSimulator's propagation): one comes
        after every source whose connected outputs have direct feed-through (they must see
        their own new inputs first); ties keep the stepping order. A cycle of such
        connections is an algebraic loop, which this master does not iterate."""
        names = [port.name for port, _ in self.plan]
        after: dict[str, set[str]] = {n: set() for n in names}
        for i in self.inputs:
            for src, _links, _seen, direct in i.sources:
                if direct and src.name != i.dst.name:
                    after[i.dst.name].add(src.name)
        order: list[str] = []
        while len(order) < len(names):
            ready = [n for n in names if n not in order and after[n] <= set(order)]
            if not ready:
                loop = sorted(n for n in names if n not in order)
                raise MasterError(f"algebraic loop through direct feed-through among "
                                  f"{loop}: the omsimulator scheme needs an acyclic "
                                  "propagation order")
            order.append(ready[0])
        by_dst = {i.dst.name: i for i in self.inputs}
        return [by_dst[n] for n in order if n in by_dst]

    def touch(self) -> None:
        """Every instance changed (FMU states restored): read everything again."""
        for port in self.ports.values():
            port.touch()


CHUNK_BYTES = 4 * 2**20  # recorder chunk size: memory grows with what is recorded, by chunks


class _Recorder:
    """The recorded signals, in chunks of :data:`CHUNK_BYTES`: nothing is allocated up
    front for the whole run, and with a ``stream`` each full chunk is handed to it (in the
    declared column order) instead of being kept, so memory stays bounded by one chunk
    whatever the run length. A row is the time and the ports' output buffer (every port's
    outputs in one array, read once per change, see :class:`_Port`) copied at once; the
    declared columns are picked from it when a chunk is done."""

    def __init__(self, refs: list[str], slaves: dict[str, Slave], ports: dict[str, _Port],
                 tracer: _Tracer, stream: Callable[[np.ndarray], None] | None = None):
        self.names = refs
        self.tracer = tracer
        self._refs: list[tuple[_Port, int]] = []
        readers: dict[str, _Port] = {}
        for ref in refs:
            inst, var = Connection.split(ref)
            if inst not in slaves:
                raise MasterError(f"recorded signal {ref}: unknown instance {inst!r}")
            v = slaves[inst].variable(var)
            if v.type != "Real":
                raise MasterError(f"recorded signal {ref}: only Real signals are recorded")
            ports[inst].need(v.valueReference)
            self._refs.append((ports[inst], v.valueReference))
            readers.setdefault(inst, ports[inst])
        self.readers = list(readers.values())  # read before each row, in this order
        self._row = self.row  # one bound method: the traced op refers to it
        self._stream = stream
        self._done: list[np.ndarray] = []  # finished chunks, declared column order
        self.rows = 0  # rows recorded in all
        self.n = 0  # rows in the current chunk

    def freeze(self, buffer, n: int) -> None:
        """After the ports' freeze: the output buffer and each column's place in it."""
        self._buffer = np.frombuffer(buffer, count=n) if n else np.zeros(0)
        self._columns = np.array([0] + [1 + port.offset + port.index[vr]
                                        for port, vr in self._refs], dtype=np.intp)
        self.chunk_rows = max(16, CHUNK_BYTES // (8 * (n + 1)))
        self.table = np.full((self.chunk_rows, n + 1), np.nan)
        self._width = n

    def record(self, t: float) -> None:
        for port in self.readers:
            port.read()
        trace = self.tracer.trace
        if trace is not None:
            trace.add("record", self._row)
        self._row(t)

    def row(self, t: float) -> None:
        """A row from the output buffer as it is (every recorded port read)."""
        if self.n == self.chunk_rows:
            self._finish_chunk()
        row = self.table[self.n]
        row[0] = t
        row[1:] = self._buffer
        self.n += 1
        self.rows += 1

    def _finish_chunk(self) -> None:
        chunk = self.table[: self.n][:, self._columns]
        if self._stream is not None:
            self._stream(chunk)
        else:
            self._done.append(chunk)
        self.n = 0

    def result(self, metadata: dict) -> Result:
        """The recorded rows (with a ``stream``: only those not streamed yet, which the
        caller hands to the stream itself; ``metadata["rows"]`` counts them all)."""
        tail = self.table[: self.n][:, self._columns]
        table = np.concatenate(self._done + [tail]) if self._done else tail
        metadata = dict(metadata, rows=self.rows)
        return Result.from_table(self.names, table, metadata)


def defer_signals() -> tuple[list[int], Callable[[], None]]:
    """Take Ctrl-C (SIGINT) and SIGTERM as flags checked between steps: an exception
    raised inside an FMU's Python code would become fmi2Fatal. Returns (the list the
    signal numbers are appended to, a function restoring the previous handlers); see
    :func:`raise_signal`."""
    flags: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        return flags, lambda: None
    previous = {sig: signal.signal(sig, lambda s, _frame: flags.append(s))
                for sig in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return flags, restore


def raise_signal(flags: list[int]) -> None:
    """Raise what the first deferred signal stands for: :class:`Terminated` for SIGTERM,
    KeyboardInterrupt for SIGINT."""
    raise Terminated() if flags[0] == signal.SIGTERM else KeyboardInterrupt()


def check_steps(slaves: dict[str, Slave], h_min: float, h_max: float, sink: LogSink,
                meta: dict, strict: bool) -> None:
    """Warn (``meta["warnings"]``, the log sink) or, if ``strict``, refuse communication
    steps in [h_min, h_max] outside the range an FMU declares its results validated for."""
    for name, s in slaves.items():
        rng = s.valid_step
        if rng is None or (rng[0] * (1 - 1e-9) <= h_min and h_max <= rng[1] * (1 + 1e-9)):
            continue
        steps = f"{h_min:g} s" if h_min == h_max else f"{h_min:g} to {h_max:g} s"
        msg = (f"instance {name!r}: communication step {steps} is outside the range "
               f"[{rng[0]:g}, {rng[1]:g}] s that {s.path.name} is validated for")
        if strict:
            raise MasterError(msg + " (--strict)")
        meta.setdefault("warnings", []).append(msg)  # the FMU itself logs a warning too


def initialize(system: System, slaves: dict[str, Slave], start_time: float,
               stop_time: float) -> None:
    """setupExperiment, enterInitializationMode, the start values, exitInitializationMode;
    an FMI error is tagged with the instance that raised it (``e.instance``)."""
    name = ""
    try:
        for inst in system.instances:
            name = inst.name
            s = slaves[name]
            s.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
            s.fmu.enterInitializationMode()
            s.initialized = True
        for inst in system.instances:
            name = inst.name
            for var, value in inst.start_values.items():
                slaves[name].set_value(var, value)
        for inst in system.instances:
            name = inst.name
            slaves[name].fmu.exitInitializationMode()
    except FMICallException as e:
        if getattr(e, "instance", None) is None:
            e.instance = name
        raise


def _fmi_error(e: FMICallException, current: str, slaves: dict[str, Slave], t: float) -> str:
    inst = getattr(e, "instance", None) or current
    detail = slaves[inst].last_error() if inst in slaves else ""
    return (f"instance {inst!r}: {e.function} returned "
            f"{STATUS.get(e.status, e.status)} at t = {t:g} s"
            + (f": {detail}" if detail else ""))


def simulate(system: System, stop_time: float, step: float, *, start_time: float = 0.0,
             algorithm: str = "gauss-seidel", sink: LogSink | None = None,
             progress: Progress | None = None, output_interval: float | None = None,
             pool: SlavePool | None = None, loop_iterations: int = 0,
             loop_tol: float = 1e-10,
             stream: Callable[[np.ndarray], None] | None = None,
             strict: bool = False) -> Result:
    """Run ``system`` from ``start_time`` to ``stop_time`` with communication step ``step``;
    record every ``output_interval`` (a multiple of the step; default: every step). With a
    ``pool`` the instances come from it (fmi2Reset) and go back to it afterwards.

    A system with an algebraic loop is refused (:meth:`_Network.refuse_loops`) unless
    ``loop_iterations`` > 0: the connections are then iterated at every communication point
    until they change by at most ``loop_tol``. With a ``stream`` the recorded rows go to it
    chunk by chunk (the returned result holds only the rows not streamed yet). A step
    outside the range an FMU declares validated (:func:`check_steps`) is a warning in
    the log and the metadata, an error with ``strict``."""
    if algorithm not in SCHEMES:
        raise MasterError(f"algorithm {algorithm!r} is not known; choose one of {SCHEMES}")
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
            "error": None,
            "environment": provenance.environment().as_dict()}
    slaves: dict[str, Slave] = {}
    recorder: _Recorder | None = None
    t = start_time
    current = ""
    wall0 = _time.perf_counter()
    # Ctrl-C and SIGTERM are deferred to the end of the current step: an exception raised
    # inside an FMU's Python code would turn into fmi2Fatal.
    interrupted, restore_signals = defer_signals()
    try:
        for inst in system.instances:
            if inst.name in slaves:
                raise MasterError(f"instance name {inst.name!r} is used twice")
            current = inst.name
            slaves[inst.name] = (pool.acquire(inst.name, inst.fmu, sink) if pool is not None
                                 else Slave(inst.name, inst.fmu, sink))
        net = _Network(system, slaves, stream)
        net.refuse_loops(loop_iterations > 0)
        check_steps(slaves, step, step, sink, meta, strict)
        recorder = net.recorder
        if algorithm == "omsimulator":
            net.propagation = net.dependency_order()
        initialize(system, slaves, start_time, stop_time)
        plan = net.plan
        propagate = net.propagate
        if net.loops:
            meta["loop_iterations"] = loop_iterations
            meta["algebraic_loops"] = describe_loops(net.loops)

            def propagate(t: float) -> None:
                net.settle(t, loop_iterations, loop_tol)
        record = recorder.record

        propagate(t)
        record(t)
        jacobi = algorithm in ("jacobi", "omsimulator")

        def advance(t: float, h: float, t_next: float) -> None:
            for port, inputs in plan:
                # Gauss-Seidel: sources stepped earlier in this step are at t + h
                if inputs is not None and not jacobi:
                    inputs.update()
                port.step(t, h)

        def finish(t: float, h: float, t_next: float) -> None:
            propagate(t_next)
            record(t_next)

        # Every step makes the same calls (module program.py): steps 1 and 2 traced, and
        # if alike, replayed as straight code from step 3 on.
        traceable = every == 1 and not net.loops
        traces: list[tuple[Trace, Trace]] = []
        loop0 = _time.perf_counter()
        for k in range(n_steps):
            t_next = start_time + (k + 1) * step
            tracing = traceable and k in (1, 2)
            if tracing:
                traces.append((Trace(), Trace()))
                net.tracer.trace = traces[-1][0]
            advance(t, step, t_next)
            net.tracer.trace = None
            t = t_next
            if interrupted:
                raise_signal(interrupted)
            if tracing:
                net.tracer.trace = traces[-1][1]
            if every == 1 or (k + 1) % every == 0 or k + 1 == n_steps:
                finish(t - step, step, t)
            else:
                propagate(t)
            net.tracer.trace = None
            if k == 2 and tracing and all(a.key() == b.key() for a, b in zip(*traces)):
                advance = compile_step(traces[1][0].ops, fmi_error, "advance")
                finish = compile_step(traces[1][1].ops, fmi_error, "finish")
                meta["fmi_calls_per_step"] = sum(op[0] in ("get", "set", "step")
                                                 for tr in traces[1] for op in tr.ops)
            if progress is not None:
                progress(t - start_time, stop_time - start_time)
        meta["stepping_time"] = _time.perf_counter() - loop0  # the loop alone
        meta["complete"] = True
    except (Exception, KeyboardInterrupt) as e:
        err = stopped(e, current, slaves, t, meta, lambda: _partial(recorder, meta, wall0))
        if err is e:
            raise
        raise err from (None if isinstance(e, FMICallException | KeyboardInterrupt) else e)
    finally:
        restore_signals()
        for s in slaves.values():
            if pool is not None:
                pool.release(s)
            else:
                s.free()
    meta["wall_time"] = _time.perf_counter() - wall0
    return recorder.result(meta)


def stopped(e: BaseException, current: str, slaves: dict[str, Slave], t: float, meta: dict,
            partial) -> MasterError:
    """The one MasterError a failed run raises (``e`` itself if it already is one), its
    message in ``meta["error"]`` and the result so far, ``partial()``, attached."""
    if isinstance(e, MasterError):
        meta["error"] = str(e)
        e.result = partial()
        return e
    sig = None
    if isinstance(e, FMICallException):
        msg = _fmi_error(e, current, slaves, t)
    elif isinstance(e, Terminated):
        msg, sig = f"terminated (SIGTERM) at t = {t:g} s", signal.SIGTERM
    elif isinstance(e, KeyboardInterrupt):
        msg, sig = f"interrupted by the user (Ctrl-C) at t = {t:g} s", signal.SIGINT
    else:
        msg = f"instance {current!r} at t = {t:g} s: {type(e).__name__}: {e}"
    meta["error"] = msg
    err = MasterError(msg, partial())
    err.signal = sig
    return err


def _partial(recorder: _Recorder | None, meta: dict, wall0: float) -> Result | None:
    meta["wall_time"] = _time.perf_counter() - wall0
    return recorder.result(meta) if recorder is not None else None
