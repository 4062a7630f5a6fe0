"""Gauss-Seidel order derived from connections and declared output dependencies."""

from __future__ import annotations

from pathlib import Path

import pytest

from fmus.errors import MasterError
from master.engine import order as order_mod
from master.engine.order import derive_order
from master.engine.system import Connection, Instance, System
from master.scenarios import bump_system


def test_bump_order(fmu_dir: Path) -> None:
    system = bump_system(fmu_dir, 0.5, True, "bump")
    order, text = derive_order(system)
    assert order == ["plant", "estimator", "controller", "road", "fault"]
    system.instances.reverse()  # the constraints do not depend on the declared order
    rev, _ = derive_order(system)
    # no output of the plant, estimator or controller has feed-through into the others, so
    # the loop may be cut anywhere; only the readers of the road and the fault are ordered
    assert rev.index("plant") < rev.index("estimator")
    assert rev.index("road") > rev.index("plant") and rev.index("fault") > rev.index("plant")
    assert "controller -> plant [F_req->F_req; no feed-through to a coupled output]" in text
    assert "cycle broken here" in text
    assert "road after plant, on no cycle" in text


def _fake(monkeypatch, tables: dict[str, dict[str, set[str]]]) -> None:
    def feedthrough(fmu: Path):
        table = tables[Path(fmu).stem]
        return table, set(table)

    monkeypatch.setattr(order_mod, "_feedthrough", feedthrough)


def _system(names: list[str], conns: list[tuple[str, str]]) -> System:
    return System("synthetic", [Instance(n, Path(f"{n}.fmu")) for n in names],
                  [Connection(a, b) for a, b in conns])


def test_cycle_broken_at_edge_without_feedthrough(monkeypatch) -> None:
    # A integrates u (y has no feed-through); B passes u straight to y; C integrates.
    _fake(monkeypatch, {"A": {"u": set()}, "B": {"u": {"y"}}, "C": {"u": set()}})
    system = _system(["C", "B", "A"], [("A.y", "B.u"), ("B.y", "C.u"), ("C.y", "A.u")])
    order, text = derive_order(system)
    assert order.index("A") < order.index("B")  # hard: B feeds A's value through
    # C.y has no feed-through, so C -> A stays forward; B.y does (from B.u), so the cycle
    # is broken at B -> C: C steps first with B's value from the start of the step.
    assert order == ["C", "A", "B"]
    assert "B -> C [y->u; no feed-through to a coupled output]: B after C, cycle broken" in text


def test_algebraic_loop_is_refused(monkeypatch) -> None:
    _fake(monkeypatch, {"A": {"u": {"y"}}, "B": {"u": {"y"}}})
    with pytest.raises(MasterError, match="algebraic loop"):
        derive_order(_system(["A", "B"], [("A.y", "B.u"), ("B.y", "A.u")]))


def test_declared_feedthrough_of_the_plant(fmu_dir: Path) -> None:
    table, inputs = order_mod._feedthrough(fmu_dir / "QuarterCar.fmu")
    assert inputs == {"zr", "zr_dot", "F_req", "alpha"}
    assert table["F_req"] == {"zs_ddot", "zus_ddot", "F_sa"}
    # zr_dot: the plant's road extrapolation until the next road input (QuarterCar.road_now)
    assert table["zr_dot"] == {"zus_ddot", "F_tire"}


def test_self_loop_of_one_instance_is_an_algebraic_loop(monkeypatch) -> None:
    _fake(monkeypatch, {"A": {"u": {"y"}}})
    with pytest.raises(MasterError, match=r"algebraic loop.*A\.y -> A\.u -> A\.y"):
        derive_order(_system(["A"], [("A.y", "A.u")]))
    # through dynamics only (u does not feed y directly): no loop
    assert order_mod.algebraic_loops([Connection("A.y", "A.u")], {"A": {"u": set()}}) == []


def test_loops_are_found_at_variable_level_and_named() -> None:
    ft = {"A": {"u": {"y"}, "v": set()}, "B": {"u": {"y"}}, "C": {"u": {"y"}}}
    conns = [Connection("A.y", "B.u"), Connection("B.y", "C.u"), Connection("C.y", "A.u")]
    assert order_mod.algebraic_loops(conns, ft) == [
        ["A.y", "B.u", "B.y", "C.u", "C.y", "A.u", "A.y"]]
    # the same instances coupled through A.v, which feeds nothing directly: no loop
    conns[-1] = Connection("C.y", "A.v")
    assert order_mod.algebraic_loops(conns, ft) == []


def test_instance_level_feedthrough_both_ways_is_not_a_loop(monkeypatch) -> None:
    """A.u -> A.y and B.u -> B.y are direct, but A.y feeds B.u while B.z (a state output)
    feeds A.w, which feeds A.x, which B only integrates: no variable-level cycle, and
    every instance is ordered."""
    _fake(monkeypatch, {"A": {"u": {"y"}, "w": {"x"}}, "B": {"u": {"y"}, "v": set()},
                        "C": {"u": set(), "v": set()}})
    system = _system(["A", "B", "C"], [("A.y", "B.u"), ("B.y", "C.u"), ("B.z", "A.w"),
                                       ("A.x", "B.v"), ("C.y", "A.u")])
    order, _ = derive_order(system)
    assert sorted(order) == ["A", "B", "C"]
