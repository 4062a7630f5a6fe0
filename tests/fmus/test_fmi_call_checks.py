"""FMI-level checks through fmpy's low-level API: value references, communication points,
call order and FMU states are checked, and a wrong call returns fmi2Error (through the
loader, fmus/loader/sftc_loader.c), never fmi2Fatal and never a silent success."""

from __future__ import annotations

import json
import math
import os

import pytest
from fmpy.fmi1 import FMICallException

from master.engine.slave import Slave
from tests.fmu_driver import Driver

ERROR = 3


def _status(call) -> int:
    try:
        call()
    except FMICallException as e:
        return e.status
    return 0


def _errors(log) -> str:
    return " | ".join(m for _, status, m in log if status >= ERROR)


@pytest.mark.parametrize("vr", [4294967286, 2**31, 2**32 - 1, 10**6, 21])
def test_undeclared_value_reference_is_an_error_and_changes_nothing(fmu_dir, vr):
    """pythonfmu passes 4294967286 to Python as -10: it must not set the 10th-from-last
    variable (alpha)."""
    with Driver(fmu_dir / "QuarterCar.fmu") as d:
        before = d.get("alpha", "F_req", "zr")
        assert _status(lambda: d.fmu.setReal([vr], [0.25])) == ERROR
        assert _status(lambda: d.fmu.getReal([vr])) == ERROR
        assert f"value reference {vr} is not declared" in _errors(d.log)
        assert d.get("alpha", "F_req", "zr") == before
        d.step(1e-3)  # the instance is intact


def test_a_bad_reference_among_good_ones_sets_none_of_them(fmu_dir):
    with Driver(fmu_dir / "QuarterCar.fmu") as d:
        alpha = d.vr(["alpha"])[0]
        for kind, call in [("Integer", lambda: d.fmu.setInteger([alpha], [1])),
                           ("Boolean", lambda: d.fmu.setBoolean([alpha], [True])),
                           ("Boolean", lambda: d.fmu.getBoolean([4294967286]))]:
            assert _status(call) == ERROR, kind
        assert "alpha, not an Integer" in _errors(d.log)
        assert d.get("alpha") == [1.0]


@pytest.mark.parametrize("point", [-1e-3, 0.5e-3, 2e-3, math.nan, math.inf])
def test_communication_point_must_be_the_fmu_time(fmu_dir, point):
    with Driver(fmu_dir / "QuarterCar.fmu") as d:
        d.step(1e-3)  # FMU time now 1 ms
        before = d.get("zs", "zdef")
        assert _status(lambda: d.fmu.doStep(point, 1e-3)) == ERROR
        assert "is not this FMU's time 0.001 s" in _errors(d.log)
        assert d.get("zs", "zdef") == before  # nothing advanced
        d.step(1e-3)  # the right point still works
        assert not any(math.isnan(x) for x in d.get("zs", "zdef"))


def test_communication_point_tolerance(fmu_dir):
    """Within 1e-9 s x max(1, |t|) of the FMU's time (libcosim's ulp) is accepted."""
    with Driver(fmu_dir / "QuarterCar.fmu") as d:
        d.fmu.doStep(0.0, 1e-3)
        d.fmu.doStep(1e-3 + 5e-10, 1e-3)
        assert _status(lambda: d.fmu.doStep(2e-3 + 5e-10 + 3e-9, 1e-3)) == ERROR


def _raw(fmu_dir, model="QuarterCar"):
    log = []
    s = Slave("raw", fmu_dir / f"{model}.fmu", lambda i, st, m: log.append((i, st, m)))
    return s, log


def test_do_step_before_initialization_is_an_error(fmu_dir):
    s, log = _raw(fmu_dir)
    try:
        assert _status(lambda: s.fmu.doStep(0.0, 1e-3)) == ERROR
        assert "fmi2DoStep is not allowed before fmi2EnterInitializationMode" in _errors(log)
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        assert _status(lambda: s.fmu.doStep(0.0, 1e-3)) == ERROR
        assert "fmi2DoStep is not allowed in initialization mode" in _errors(log)
        assert _status(lambda: s.fmu.enterInitializationMode()) == ERROR
        s.fmu.exitInitializationMode()
        s.fmu.doStep(0.0, 1e-3)  # now it may
    finally:
        s.free()


def test_do_step_after_terminate_is_an_error_until_reset(fmu_dir):
    with Driver(fmu_dir / "QuarterCar.fmu") as d:
        d.step(1e-3)
        d.fmu.terminate()
        assert _status(lambda: d.fmu.doStep(1e-3, 1e-3)) == ERROR
        assert "fmi2DoStep is not allowed after fmi2Terminate" in _errors(d.log)
        assert _status(lambda: d.fmu.terminate()) == ERROR
        d.fmu.reset()
        d.fmu.setupExperiment(startTime=0.0)
        d.fmu.enterInitializationMode()
        d.fmu.exitInitializationMode()
        d.fmu.doStep(0.0, 1e-3)
        d.slave.initialized = True


MALFORMED = [
    os.urandom(64),
    b"",
    b"\xff\xfe\x00garbage",
    b"[1, 2, 3]",
    json.dumps({"variables": {}, "time": 0.0}).encode(),
    json.dumps({"variables": {"ms": "x"}, "time": 0.0, "error": None, "core": None}).encode(),
    json.dumps({"variables": {}, "time": float("nan"), "error": None, "core": None}).encode(),
]


@pytest.mark.parametrize("blob", MALFORMED, ids=range(len(MALFORMED)))
def test_malformed_serialized_state_is_an_error_not_fatal(fmu_dir, blob):
    with Driver(fmu_dir / "QuarterCar.fmu") as d:
        assert _status(lambda: d.fmu.deSerializeFMUstate(bytes(blob))) == ERROR
        assert "malformed FMU state" in _errors(d.log)
        d.step(1e-3)  # the instance is intact


def test_state_of_another_fmu_is_rejected(fmu_dir):
    with Driver(fmu_dir / "RoadProfile.fmu") as road:
        blob = road.fmu.serializeFMUstate(road.fmu.getFMUstate())
    with Driver(fmu_dir / "QuarterCar.fmu") as d:
        d.step(1e-3)
        before = d.get("zs", "alpha")
        state = d.fmu.deSerializeFMUstate(blob)  # well formed: accepted here
        assert _status(lambda: d.fmu.setFMUstate(state)) == ERROR
        assert "belongs to another FMU" in _errors(d.log)
        d.fmu.freeFMUstate(state)
        assert d.get("zs", "alpha") == before
        d.step(1e-3)


def test_many_bad_references_in_one_call_are_one_message(fmu_dir):
    n = 200_000
    with Driver(fmu_dir / "QuarterCar.fmu") as d:
        before = d.get("alpha", "F_req", "zr")
        alpha = d.vr(["alpha"])[0]
        bad = [10**6 + k for k in range(n)]
        assert _status(lambda: d.fmu.setReal([alpha] + bad, [0.25] * (n + 1))) == ERROR
        assert _status(lambda: d.fmu.getReal(bad)) == ERROR
        errors = [m for _, status, m in d.log if status >= ERROR]
        assert len(errors) == 2, errors[:5]
        assert all(f"and {n - 3} more of the {n + 1 - (m.startswith('fmi2GetReal'))}" in m
                   for m in errors), errors
        assert d.get("alpha", "F_req", "zr") == before  # nothing set, not even alpha


def test_a_fixed_parameter_set_while_stepping_is_an_error(fmu_dir):
    with Driver(fmu_dir / "QuarterCar.fmu", {"ms": 300.0}) as d, \
            Driver(fmu_dir / "QuarterCar.fmu", {"ms": 300.0}, name="twin") as twin:
        d.set(zr=0.01)
        twin.set(zr=0.01)
        d.step(1e-3)
        twin.step(1e-3)
        assert _status(lambda: d.fmu.setReal(d.vr(["ms"]), [400.0])) == ERROR
        assert "parameter ms is fixed" in _errors(d.log)
        assert d.get("ms") == [300.0]  # what it reports is what it computes with
        for _ in range(20):
            d.step(1e-3)
            twin.step(1e-3)
        assert d.get("zs", "zdef") == twin.get("zs", "zdef")
        d.fmu.reset()  # after fmi2Reset a parameter may be set again
        d.t = 0.0
        d.fmu.setupExperiment(startTime=0.0)
        d.fmu.enterInitializationMode()
        d.fmu.setReal(d.vr(["ms"]), [400.0])
        d.fmu.exitInitializationMode()
        assert d.get("ms") == [400.0]
