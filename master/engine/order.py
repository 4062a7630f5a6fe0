"""A Gauss-Seidel stepping order derived from the connection graph and the FMUs' declared
output dependencies (``ModelStructure/Outputs/Unknown/@dependencies``).

Every connection ``A.y -> B.u`` between two instances is one of:

* **feed-through** (hard): ``u`` has direct feed-through to an output of ``B`` that is itself
  connected to some input. ``B``'s coupled outputs at a communication point depend on ``A``'s
  value at that point, so ``A`` must step (and be read) before ``B``. A cycle of such edges is
  an algebraic loop, which a fixed-point-free master cannot resolve: :class:`MasterError`.
* **integrating** (soft): ``u`` reaches no coupled output directly; ``B`` only integrates it.

Soft edges on a cycle of the connection graph are kept forward (``A`` before ``B``: ``B``
integrates ``A``'s output at the end of the step, the point of Gauss-Seidel) where that
creates no cycle, first those whose source output has no feed-through itself (its value
after ``A``'s step is final), then the others; a soft edge that would close a cycle is
**broken**: ``B`` steps first and holds ``A``'s value at the start of the step.
Soft edges on no cycle gain nothing from Gauss-Seidel (reading the source at ``t + h``
only anticipates the signal by one step) and keep the FMI 2.0 meaning of an input set
before ``fmi2DoStep(t, h)``: its value at ``t``. So their destination goes first.
Remaining ties keep the system's declared instance order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description

from fmus.errors import MasterError

from .system import Connection, System


@dataclass
class _Edge:
    src: str
    dst: str
    pairs: list[tuple[str, str]] = field(default_factory=list)  # (src var, dst var)
    through: list[str] = field(default_factory=list)  # "u -> y" feed-through paths in dst
    src_ft: bool = False  # some connected source output has feed-through in src
    cyclic: bool = False
    kind: str = ""  # "feed-through", "forward", "broken", "start-of-step", "free"


def feedthrough_of(md) -> tuple[dict[str, set[str]], set[str]]:
    """{input: outputs depending on it directly} and the inputs of one FMU's model
    description (fmpy's ``ModelDescription``)."""
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    by_input: dict[str, set[str]] = {u: set() for u in inputs}
    for out in md.outputs:
        deps = out.dependencies
        # FMI 2.0: no dependencies attribute means "depends on every input".
        names = inputs if deps is None else {d.name for d in deps if d.name in inputs}
        for u in names:
            by_input[u].add(out.variable.name)
    return by_input, inputs


def _feedthrough(fmu: Path) -> tuple[dict[str, set[str]], set[str]]:
    """:func:`feedthrough_of` the FMU file ``fmu``."""
    return feedthrough_of(read_model_description(str(fmu)))


def algebraic_loops(connections: list[Connection],
                    feedthrough: dict[str, dict[str, set[str]]]) -> list[list[str]]:
    """The algebraic loops of a system: cycles of connections and direct feed-through.

    Graph over variables ``instance.variable``: a connection is an edge from the source
    output to the destination input, and an input with direct feed-through to an output
    of the same instance (``feedthrough[instance][input]``) an edge to that output. Every
    strongly connected component with more than one variable is a loop (a self-loop of
    one instance included: ``A.y -> A.u`` with ``u`` feeding ``y``); each is returned as
    one cycle through it, a list of variables starting at an output, so a message can
    name it. Empty when the system has none."""
    adj: dict[str, list[str]] = {}
    for c in connections:
        adj.setdefault(c.src, []).append(c.dst)
        inst, var = Connection.split(c.dst)
        for y in sorted(feedthrough.get(inst, {}).get(var, ())):
            adj.setdefault(c.dst, []).append(f"{inst}.{y}")
    sources = {c.src for c in connections}
    return sorted(_cycle(comp, adj, min(v for v in comp if v in sources))
                  for comp in _components(adj) if len(comp) > 1)


def _components(adj: dict[str, list[str]]) -> list[set[str]]:
    """The strongly connected components of ``adj`` (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    comps: list[set[str]] = []
    for root in sorted(adj):
        if root in index:
            continue
        work = [(root, 0)]
        while work:
            v, i = work.pop()
            if i == 0:
                index[v] = low[v] = len(index)
                stack.append(v)
                on_stack.add(v)
            succ = adj.get(v, [])
            if i < len(succ):
                work.append((v, i + 1))
                w = succ[i]
                if w not in index:
                    work.append((w, 0))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            if low[v] == index[v]:
                comps.append(_pop_component(v, stack, on_stack))
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
    return comps


def _pop_component(v: str, stack: list[str], on_stack: set[str]) -> set[str]:
    comp = set()
    while True:
        w = stack.pop()
        on_stack.discard(w)
        comp.add(w)
        if w == v:
            return comp


def _cycle(comp: set[str], adj: dict[str, list[str]], start: str) -> list[str]:
    """One cycle inside the component ``comp``, walked from ``start`` until it closes."""
    path, seen, v = [start], {start}, start
    while True:
        v = next(w for w in adj[v] if w in comp)
        if v in seen:
            return path[path.index(v):] + [v]
        path.append(v)
        seen.add(v)


def describe_loops(loops: list[list[str]]) -> str:
    """One line naming every algebraic loop, e.g. ``a.y -> b.u -> b.z -> a.v -> a.y``."""
    return "; ".join(" -> ".join(loop) for loop in loops)


def _reaches(adj: dict[str, set[str]], a: str, b: str) -> bool:
    seen, todo = {a}, [a]
    while todo:
        n = todo.pop()
        if n == b:
            return True
        for m in adj[n] - seen:
            seen.add(m)
            todo.append(m)
    return False


def _toposort(names: list[str], adj: dict[str, set[str]]) -> list[str]:
    rank = {n: i for i, n in enumerate(names)}
    indeg = {n: 0 for n in names}
    for a in names:
        for b in adj[a]:
            indeg[b] += 1
    ready = sorted((n for n in names if indeg[n] == 0), key=rank.get)
    order = []
    while ready:
        n = ready.pop(0)
        order.append(n)
        for m in adj[n]:
            indeg[m] -= 1
            if indeg[m] == 0:
                ready.append(m)
        ready.sort(key=rank.get)
    return order


def derive_order(system: System) -> tuple[list[str], str]:
    """The Gauss-Seidel stepping order of ``system`` and a human-readable explanation."""
    names = [i.name for i in system.instances]
    ft: dict[str, dict[str, set[str]]] = {}
    for inst in system.instances:
        ft[inst.name], _ = _feedthrough(inst.fmu)
    edges = _edges(system, ft)
    loops = algebraic_loops(system.connections, ft)
    if loops:
        raise MasterError(f"algebraic loop (direct feed-through all around): "
                          f"{describe_loops(loops)}; no stepping order can resolve it")
    order = _toposort(names, _classify(edges, names))
    return order, _explain(order, names, edges)


def _edges(system: System, ft: dict[str, dict[str, set[str]]]) -> dict[tuple[str, str], _Edge]:
    """The connections between instances, grouped per (source, destination), with their
    feed-through paths and whether they lie on a cycle of the instance graph."""
    edges: dict[tuple[str, str], _Edge] = {}
    connected_out: dict[str, set[str]] = {n: set() for n in ft}
    for c in system.connections:
        s, sv = Connection.split(c.src)
        d, dv = Connection.split(c.dst)
        for inst in (s, d):
            if inst not in ft:
                raise MasterError(f"connection {c.src} -> {c.dst}: unknown instance {inst!r}")
        connected_out[s].add(sv)
        if s != d:
            edges.setdefault((s, d), _Edge(s, d)).pairs.append((sv, dv))
    full: dict[str, set[str]] = {n: set() for n in ft}
    for e in edges.values():
        for sv, dv in e.pairs:
            e.through += [f"{dv} -> {y}" for y in sorted(ft[e.dst].get(dv, set())
                                                          & connected_out[e.dst])]
            e.src_ft = e.src_ft or any(sv in outs for outs in ft[e.src].values())
        full[e.src].add(e.dst)
    for e in edges.values():
        e.cyclic = _reaches(full, e.dst, e.src)
    return edges


def _classify(edges: dict[tuple[str, str], _Edge], names: list[str]) -> dict[str, set[str]]:
    """Each edge's kind (module doc) and the precedence graph they give."""
    adj: dict[str, set[str]] = {n: set() for n in names}

    def keep(e: _Edge, kind: str) -> None:  # forward, unless it would close a cycle
        if _reaches(adj, e.dst, e.src):
            e.kind = "broken"
        else:
            adj[e.src].add(e.dst)
            e.kind = kind

    for e in edges.values():
        if e.through:
            # no variable-level loop, but instance-level feed-through both ways (through
            # different variables): one of them must hold its value from the step start
            keep(e, "feed-through")
    soft = sorted((e for e in edges.values() if not e.through and e.cyclic),
                  key=lambda e: (e.src_ft, names.index(e.src), names.index(e.dst)))
    for e in soft:
        keep(e, "forward")
    for e in edges.values():
        if e.kind:
            continue
        if not _reaches(adj, e.src, e.dst):
            adj[e.dst].add(e.src)
            e.kind = "start-of-step"
        else:
            e.kind = "free"
    return adj


def _explain(order: list[str], declared: list[str], edges: dict[tuple[str, str], _Edge]) -> str:
    lines = [f"Gauss-Seidel order: {', '.join(order)}"
             + ("" if order == declared else f" (declared: {', '.join(declared)})")]
    why = {
        "feed-through": "must step first: {dst} passes it straight to a coupled output",
        "forward": "steps first: {dst} integrates {src}'s output at the end of the step",
        "broken": "cycle broken here: {dst} steps first and holds {src}'s value from the "
                  "start of the step",
        "start-of-step": "on no cycle, so {dst} steps first and reads {src} at the start of "
                         "the step (FMI input semantics; Gauss-Seidel would only anticipate "
                         "it by one step)",
        "free": "already ordered by the edges above",
    }
    pos = {n: i for i, n in enumerate(order)}
    for e in sorted(edges.values(), key=lambda e: (pos[e.src], pos[e.dst])):
        sig = ", ".join(f"{sv}->{dv}" for sv, dv in e.pairs)
        ft = (f"; feed-through {', '.join(e.through)}" if e.through
              else "; no feed-through to a coupled output")
        rel = "before" if pos[e.src] < pos[e.dst] else "after"
        lines.append(f"- {e.src} -> {e.dst} [{sig}{ft}]: {e.src} {rel} {e.dst}, "
                     + why[e.kind].format(src=e.src, dst=e.dst))
    free = [n for n in order if not any(n in k for k in edges)]
    if free:
        lines.append(f"- unconnected, declared order kept: {', '.join(free)}")
    return "\n".join(lines)


def ordered(system: System) -> System:
    """A copy of ``system`` with its instances in the derived Gauss-Seidel order."""
    order, _ = derive_order(system)
    return System(system.name, [system.instance(n) for n in order], list(system.connections),
                  list(system.outputs), dict(system.signals))
