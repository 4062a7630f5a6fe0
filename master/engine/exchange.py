"""The exchange: a system's connections over the instances' per-step FMI calls.

Value references and ctypes buffers are built once and each instance is called through
its :class:`~master.engine.fmi.Calls`. Each instance is read in one call per change (a
step, a set of its inputs, a restored state; after a set only its outputs with declared
direct feed-through), and links and recorder share what was read; each destination gets
all its connected inputs in one ``fmi2SetReal``, issued only when one of its sources
changed. The values exchanged are exactly those of reading and writing every connection
every time (tests/master/test_algorithms.py, bit for bit).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from fmus.errors import MasterError

from .fmi import Calls, fail
from .order import algebraic_loops, describe_loops, feedthrough_of
from .recorder import Recorder
from .slave import Slave
from .system import Connection, System


class Port:
    """Direct access to one instance's Real variables.

    Every Real the master reads from the instance (for links and recorder) sits in one
    buffer, fetched in one call and shared. It is fetched again only when it may have
    changed, from two counters: ``state_version`` (a step or a restored state: every
    output may change) and ``version`` (also every set: outputs that the FMU declares with
    direct feed-through, or without declared dependencies, may change). The buffer holds
    the state-only outputs first (``ModelStructure``: no input among their dependencies),
    then the others, so after a set only the second part is fetched again. A failed call
    raises fmpy's ``FMICallException`` as fmpy would, tagged with the instance.
    """

    def __init__(self, slave: Slave, calls: Calls):
        self.name = slave.name
        self.calls = calls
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

    def read(self):
        """The output buffer, up to date (fetched again only what may have changed)."""
        seen_state, seen = self._read
        if seen_state != self.state_version:
            if self._n_all:
                self._get(self._all_vr, self._n_all, self.out)
        elif seen != self.version:
            if self._n_direct:
                self._get(self._direct_vr, self._n_direct, self._direct_out)
        else:
            return self.out
        self._read = (self.state_version, self.version)
        return self.out

    def _get(self, vrs, n: int, values) -> None:
        calls = self.calls
        status = calls.get(calls.component, vrs, n, values)
        if status > 1:
            fail("get", self.name, status)

    def set(self, vrs, n: int, values) -> None:
        self.version += 1
        calls = self.calls
        status = calls.set(calls.component, vrs, n, values)
        if status > 1:
            fail("set", self.name, status)

    def step(self, t: float, h: float) -> None:
        self.version += 1
        self.state_version += 1
        calls = self.calls
        status = calls.step(calls.component, t, h, 1)
        if status > 1:
            fail("step", self.name, status)

    def touch(self) -> None:
        """The instance changed as a whole (its FMU state was restored)."""
        self.version += 1
        self.state_version += 1


class Link(NamedTuple):
    """One connection inside a destination's inputs: where its value is in the source's
    output buffer and in the input buffer."""

    output: int
    input: int


@dataclass(slots=True)
class Source:
    """One source instance of a destination's inputs. ``direct``: some link reads an
    output a set may change, so the source's ``version`` decides whether it changed, else
    its ``state_version``; ``seen``: that counter when the links were last copied."""

    port: Port
    links: list[Link]
    direct: bool
    seen: int = -1


class Inputs:
    """Every connected Real input of one destination: one ``fmi2SetReal`` for all of them,
    issued only when one of its sources may have changed what it sends since the last one
    (setting again the values an input already holds would change nothing)."""

    def __init__(self, dst: Port, buffer, offset: int):
        self.dst = dst
        self._pending: list[tuple[Port, list[tuple[int, int]]]] = []  # (src, [(vr, j)])
        self.sources: list[Source] = []
        self.vrs: list[int] = []
        self.names: list[str] = []
        self.buffer, self.offset = buffer, offset

    def add(self, src: Port, pairs: list[tuple[int, int, str]]) -> None:
        wires = []
        for s_vr, d_vr, d_name in pairs:
            src.need(s_vr)
            wires.append((s_vr, self.offset + len(self.vrs)))
            self.vrs.append(d_vr)
            self.names.append(d_name)
        self._pending.append((src, wires))

    def freeze(self) -> None:
        """After the ports' freeze: buffer positions and which counter each source uses."""
        for src, wires in self._pending:
            self.sources.append(Source(src, [Link(src.index[vr], j) for vr, j in wires],
                                       any(src.direct(vr) for vr, _ in wires)))
        self.vr = (ctypes.c_uint * max(len(self.vrs), 1))(*self.vrs)
        self.n = len(self.vrs)
        self.values = (ctypes.c_double * max(self.n, 1)).from_buffer(self.buffer,
                                                                     8 * self.offset)

    def invalidate(self) -> None:
        for source in self.sources:
            source.seen = -1

    def update(self) -> None:
        buf = self.buffer
        changed = False
        for source in self.sources:
            src = source.port
            version = src.version if source.direct else src.state_version
            if version != source.seen:
                out = src.read()
                for i, j in source.links:
                    buf[j] = out[i]
                source.seen = version
                changed = True
        if changed:
            self.dst.set(self.vr, self.n, self.values)


@dataclass(frozen=True, slots=True)
class Driven:
    """An input the master sets to ``f(t)`` at every communication point; its value sits
    at ``index`` of the input buffer (``value`` views it). ``inputs``: the destination's
    connected inputs, written again after it (a link into the same input wins)."""

    name: str
    port: Port
    vr: object  # ctypes array of one value reference
    value: object  # ctypes array of one double, in the input buffer
    index: int
    f: Callable[[float], float]
    inputs: Inputs | None


class Stage(NamedTuple):
    """One instance in stepping order and its connected inputs (None: it has none)."""

    port: Port
    inputs: Inputs | None


def _grouped(system: System, slaves: dict[str, Slave]) -> dict[str, dict[str, list]]:
    """The connections checked, as {destination: {source: [(src vr, dst vr, dst name)]}}."""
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
    return grouped


def _signals(system: System, slaves: dict[str, Slave]) -> list[tuple]:
    """The driven inputs checked, as [(ref, instance, vr, f)]."""
    out = []
    for ref, f in system.signals.items():
        inst, var = Connection.split(ref)
        if inst not in slaves:
            raise MasterError(f"driven signal {ref}: unknown instance {inst!r}")
        out.append((ref, inst, slaves[inst].variable(var, {"input"}).valueReference, f))
    return out


class Network:
    """The connections of a system over :class:`Port` s: per destination one
    :class:`Inputs`, in stepping order (``plan``), all input values in one buffer
    (``values``: links in plan order, then the driven signals), and the recorder."""

    def __init__(self, system: System, slaves: dict[str, Slave],
                 calls: dict[str, Calls] | None = None,
                 stream: Callable[[np.ndarray], None] | None = None):
        self.ports = {name: Port(s, calls[name] if calls is not None else Calls.of(s))
                      for name, s in slaves.items()}
        grouped = _grouped(system, slaves)
        signals = _signals(system, slaves)
        n_links = sum(len(p) for by_src in grouped.values() for p in by_src.values())
        self.n_values = n_links + len(signals)
        self.values = (ctypes.c_double * max(self.n_values, 1))()
        self.plan = self._plan(system, grouped)
        self.inputs = [i for _, i in self.plan if i is not None]
        self.propagation = self.inputs  # the order of propagate(); see dependency_order()
        by_port = {i.dst.name: i for i in self.inputs}
        self.driven = [
            Driven(ref, self.ports[inst], (ctypes.c_uint * 1)(vr),
                   (ctypes.c_double * 1).from_buffer(self.values, 8 * (n_links + k)),
                   n_links + k, f, by_port.get(inst))
            for k, (ref, inst, vr, f) in enumerate(signals)]
        self.input_names = [n for i in self.inputs for n in i.names] + [d.name
                                                                       for d in self.driven]
        self.recorder = Recorder(system.recorded(), slaves, self.ports, stream)
        self.loops = algebraic_loops(system.connections,
                                     {n: feedthrough_of(s.md)[0] for n, s in slaves.items()})
        self._freeze()

    def _plan(self, system: System, grouped: dict[str, dict[str, list]]) -> list[Stage]:
        """The instances in stepping order with their inputs (links in this order in
        the input buffer)."""
        plan, offset = [], 0
        for inst in system.instances:
            port = self.ports[inst.name]
            inputs = None
            if grouped.get(inst.name):
                inputs = Inputs(port, self.values, offset)
                for s_inst, pairs in grouped[inst.name].items():
                    inputs.add(self.ports[s_inst], pairs)
                offset += len(inputs.vrs)
            plan.append(Stage(port, inputs))
        return plan

    def _freeze(self) -> None:
        """Every port's outputs in one buffer, so that the recorder copies a row at once;
        then the inputs' and the recorder's positions in it."""
        n_outputs = sum(port.size for port in self.ports.values())
        self.outputs = (ctypes.c_double * max(n_outputs, 1))()
        offset = 0
        for port in self.ports.values():
            port.freeze(self.outputs, offset)
            offset += port.size
        for i in self.inputs:
            i.freeze()
        self.recorder.freeze(self.outputs, n_outputs)

    def propagate(self, t: float) -> None:
        """Inputs at the communication point ``t``, in stepping order, so that chains of
        direct feed-through resolve and every recorded output is consistent."""
        values = self.values
        for d in self.driven:
            values[d.index] = float(d.f(t))
            d.port.set(d.vr, 1, d.value)
            if d.inputs is not None:  # a link into the same input must be written again
                d.inputs.invalidate()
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

    def dependency_order(self) -> list[Inputs]:
        """The destinations in dependency order (OMSimulator's propagation): one comes
        after every source whose connected outputs have direct feed-through (they must see
        their own new inputs first); ties keep the stepping order. A cycle of such
        connections is an algebraic loop, which this master does not iterate."""
        names = [port.name for port, _ in self.plan]
        after: dict[str, set[str]] = {n: set() for n in names}
        for i in self.inputs:
            for source in i.sources:
                if source.direct and source.port.name != i.dst.name:
                    after[i.dst.name].add(source.port.name)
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
