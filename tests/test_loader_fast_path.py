"""The loader's fast path of fmi2GetReal / fmi2SetReal (fmus/loader/sftc_loader.c): it
serves the gets and sets of a run without pythonfmu's Python calls, with results
bit-identical to pythonfmu's path (SFTC_NO_FAST_PATH=1), and leaves every other call to
pythonfmu."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from fmus.build import DEFAULT_OUT, build_all


@pytest.fixture(scope="module")
def system():
    from master.scenarios import bump_system

    build_all(DEFAULT_OUT)
    return bump_system(DEFAULT_OUT, 0.5, True, "fast", "realistic")


def _run(system, monkeypatch, fast: bool):
    from master.engine.cosim import simulate

    if fast:
        monkeypatch.delenv("SFTC_NO_FAST_PATH", raising=False)
    else:
        monkeypatch.setenv("SFTC_NO_FAST_PATH", "1")
    return simulate(system, 1.5, 1e-3, sink=lambda *a: None)


def _count_python_calls(monkeypatch) -> dict:
    """Count the calls pythonfmu makes of get_real / set_real on every loaded slave class."""
    calls = {"get_real": 0, "set_real": 0}
    bases = [m for name, m in sys.modules.items()
             if name.startswith("sftc_") and name.endswith(".slaves.base")]
    assert bases, "no FMU slave module loaded"
    for m in bases:
        for name in calls:
            original = getattr(m.FtcSlave, name)

            def counted(self, *a, _f=original, _n=name):
                calls[_n] += 1
                return _f(self, *a)
            monkeypatch.setattr(m.FtcSlave, name, counted)
    return calls


def test_fast_path_results_equal_pythonfmus_path_bit_for_bit(system, monkeypatch) -> None:
    slow = _run(system, monkeypatch, fast=False)
    fast = _run(system, monkeypatch, fast=True)
    assert slow.names == fast.names and len(slow.data) == 1501
    for name in slow.names:
        assert np.array_equal(slow[name], fast[name]), name


def test_fast_path_serves_the_output_gets_and_input_sets(system, monkeypatch) -> None:
    """With the fast path, pythonfmu calls the slaves' get_real / set_real only where the
    fast path does not apply (start values, parameters): a few times a run; without it, on
    every exchange."""
    _run(system, monkeypatch, fast=True)  # the FMUs' modules are loaded now
    calls = _count_python_calls(monkeypatch)
    _run(system, monkeypatch, fast=False)
    slow = dict(calls)
    calls.update(get_real=0, set_real=0)
    _run(system, monkeypatch, fast=True)
    steps = 1500
    assert slow["get_real"] > 5 * steps and slow["set_real"] > 4 * steps, slow
    assert calls["get_real"] < 50, calls  # outputs: served in C
    assert calls["set_real"] < 50, calls  # the plant's too (its road hook in C)


def _session(fmu, monkeypatch, fast: bool) -> list:
    """One plant driven through good steps, a rejected input and a reset: every status,
    value, status inquiry and log line, in order."""
    from fmpy.fmi1 import FMICallException

    from tests.fmu_driver import Driver

    if fast:
        monkeypatch.delenv("SFTC_NO_FAST_PATH", raising=False)
    else:
        monkeypatch.setenv("SFTC_NO_FAST_PATH", "1")
    seen = []

    def call(f, *a, **kw):
        try:
            seen.append(("ok", f(*a, **kw)))
        except FMICallException as e:
            seen.append(("status", e.status))

    with Driver(fmu) as d:
        for k in range(4):
            call(d.set, zr=0.01 * k, zr_dot=0.1, F_req=300.0 * k, alpha=0.5)
            call(d.get, "zs", "zdef_dot", "F_sa", "F_tire")
            call(d.step, 1e-3)
            call(d.get, "zs", "zdef_dot", "F_sa", "F_tire")
        call(d.get, "ms", "alpha")  # not outputs: pythonfmu's path
        call(d.set, alpha=2.0)  # out of range: the step discards and says why
        call(d.step, 1e-3)
        call(d.fmu.getRealStatus, 2)  # fmi2LastSuccessfulTime
        call(d.fmu.getBooleanStatus, 3)  # fmi2Terminated
        call(d.get, "zs", "F_sa")
        call(d.fmu.reset)
        call(d.fmu.getRealStatus, 2)
        seen.append(("log", [(s, m) for _, s, m in d.log]))
    return seen


def test_fast_path_calls_equal_pythonfmus_path_including_errors(monkeypatch) -> None:
    """Values, statuses (a discarded step), the status inquiries and the log lines of a
    session are those of pythonfmu's path, in the same order."""
    fmu = build_all(DEFAULT_OUT, models=["QuarterCar"])["QuarterCar"]
    fast = _session(fmu, monkeypatch, True)
    slow = _session(fmu, monkeypatch, False)
    assert fast == slow
    log = fast[-1][1]
    assert any("alpha" in m for _, m in log), log  # the rejected input was reported
