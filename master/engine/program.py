"""The step program: a fixed-step run's steps, recorded once, replayed as straight code.

In a fixed-step run every communication step makes the same FMI calls in the same order:
each instance steps once, and what the exchange (:mod:`master.engine.exchange`) reads and
sets again depends only on which instances changed since, which is the same from one step
to the next. :class:`StepProgram` records the calls two steps make through the
instances' :class:`~master.engine.fmi.Calls` (the exchange is not involved: it calls
what it was given); when both made the same calls, they are written out once as a Python
function without loops, version counters or method calls, which runs every further step.
Before each set of a destination's inputs the program copies every one of its links from
the sources' output buffers (the exchange copies only those of changed sources; the
others hold what they held), before a driven input's set it evaluates the signal; the
recorded row comes last. The same FMI calls with the same arguments in the same order:
the results are bit-identical (tests/master/test_algorithms.py), and a call that fails raises as
the exchange would.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import NamedTuple

from .exchange import Driven, Inputs, Network, Port
from .fmi import Calls, fail

StepFn = Callable[[float, float, float], None]  # (t, h, t_next)


class Call(NamedTuple):
    """One recorded FMI call: ``kind`` "get", "set" (``vrs``, ``n``, ``values``) or
    "step", made on ``port``."""

    kind: str
    port: Port
    vrs: object = None
    n: int = 0
    values: object = None

    def key(self) -> tuple:
        """What two steps must share (ports and buffers by identity)."""
        return (self.kind, id(self.port), id(self.vrs), self.n, id(self.values))


class StepProgram:
    """Records the calls of the functions wrapped by :meth:`recorded` (one list per
    call); :meth:`compiled` makes the straight-line functions once two steps agree."""

    def __init__(self, net: Network):
        self._net = net
        self._owners: dict[int, Inputs | Driven] = {id(i.vr): i for i in net.inputs}
        self._owners.update({id(d.vr): d for d in net.driven})
        self._traces: list[list[Call]] = []
        self.calls_per_step: int | None = None  # once compiled

    def recorded(self, fn: StepFn) -> StepFn:
        """``fn`` with every FMI call it makes recorded, in a new list per call."""
        def run(t: float, h: float, t_next: float) -> None:
            trace: list[Call] = []
            self._traces.append(trace)
            plain = {name: port.calls for name, port in self._net.ports.items()}
            for name, port in self._net.ports.items():
                port.calls = _recording(port, plain[name], trace)
            try:
                fn(t, h, t_next)
            finally:
                for name, port in self._net.ports.items():
                    port.calls = plain[name]
        return run

    def compiled(self, advance: StepFn, finish: StepFn) -> tuple[StepFn, StepFn]:
        """After two recorded steps (``advance`` then ``finish``, twice): their compiled
        forms if both steps made the same calls, else ``advance`` and ``finish``."""
        a1, f1, a2, f2 = self._traces[-4:]
        self._traces.clear()
        same = all([c.key() for c in x] == [c.key() for c in y]
                   for x, y in ((a1, a2), (f1, f2)))
        if not same:
            return advance, finish
        self.calls_per_step = len(a2) + len(f2)
        return (self._compile(a2, "advance", record=False),
                self._compile(f2, "finish", record=True))

    def _compile(self, calls: list[Call], name: str, record: bool) -> StepFn:
        env: dict = {"_fail": fail, "_row": self._net.recorder.row}
        lines = [f"def {name}(t, h, t_next):"]

        def buffer(x) -> str:
            env.setdefault(f"b{id(x)}", x)
            return f"b{id(x)}"

        for i, c in enumerate(calls):
            env.update({f"f{i}": getattr(c.port.calls, c.kind),
                        f"c{i}": c.port.calls.component, f"p{i}": c.port.name})
            if c.kind == "step":
                lines.append(f"    s = f{i}(c{i}, t, h, 1)")
            else:
                lines += self._before_set(c, i, env, buffer) if c.kind == "set" else []
                env.update({f"v{i}": c.vrs, f"n{i}": c.n})
                lines.append(f"    s = f{i}(c{i}, v{i}, n{i}, {buffer(c.values)})")
            lines.append(f"    if s > 1: _fail({c.kind!r}, p{i}, s)")
        if record:
            lines.append("    _row(t_next)")
        if len(lines) == 1:
            lines.append("    pass")
        exec(compile("\n".join(lines), f"<step program {name}>", "exec"), env)  # noqa: S102
        return env[name]

    def _before_set(self, c: Call, i: int, env: dict, buffer) -> list[str]:
        """The copies of a destination's links, or the evaluation of a driven signal."""
        owner = self._owners[id(c.vrs)]
        values = buffer(self._net.values)
        if isinstance(owner, Driven):
            env[f"g{i}"] = owner.f
            return [f"    {values}[{owner.index}] = float(g{i}(t_next))"]
        return [f"    {values}[{j}] = {buffer(source.port.out)}[{k}]"
                for source in owner.sources for k, j in source.links]


def _recording(port: Port, calls: Calls, trace: list[Call]) -> Calls:
    """``calls`` that first append what they are asked to ``trace``."""
    get, set_, step = calls.get, calls.set, calls.step

    def rec_get(c, vrs, n, values):
        trace.append(Call("get", port, vrs, n, values))
        return get(c, vrs, n, values)

    def rec_set(c, vrs, n, values):
        trace.append(Call("set", port, vrs, n, values))
        return set_(c, vrs, n, values)

    def rec_step(c, t, h, no_set_prior):
        trace.append(Call("step", port))
        return step(c, t, h, no_set_prior)

    return replace(calls, get=rec_get, set=rec_set, step=rec_step)
