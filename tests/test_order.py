"""Gauss-Seidel order derived from connections and declared output dependencies."""

from __future__ import annotations

from pathlib import Path

import pytest

from master.engine import order as order_mod
from master.engine.order import derive_order
from master.engine.slave import MasterError
from master.engine.system import Connection, Instance, System
from master.scenarios import bump_system


def test_bump_order(fmu_dir: Path) -> None:
    system = bump_system(fmu_dir, 0.5, True, "bump")
    order, text = derive_order(system)
    assert order == ["plant", "estimator", "controller", "road", "fault"]
    system.instances.reverse()  # the constraints do not depend on the declared order
    rev, _ = derive_order(system)
    assert rev[0] == "plant" and rev.index("estimator") < rev.index("controller")
    assert rev.index("road") > 0  # the road only has to come after its reader
    assert "feed-through zdef_dot -> F_req" in text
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
    assert table["zr_dot"] == set()
