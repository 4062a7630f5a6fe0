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
            r = f(*a, **kw)
            seen.append(("ok", "nan" if isinstance(r, float) and r != r else r))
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
        call(d.fmu.getRealStatus, 2)  # NaN again: as just instantiated
        call(d.fmu.getBooleanStatus, 3)
        # the new slave pythonfmu made at the reset serves the calls now
        call(d.fmu.setupExperiment, startTime=0.0)
        call(d.fmu.enterInitializationMode)
        call(d.fmu.exitInitializationMode)
        d.t = 0.0
        for k in range(3):
            call(d.set, zr=0.02, zr_dot=0.0, F_req=-200.0 * k, alpha=0.7)
            call(d.step, 1e-3)
            call(d.get, "zs", "zdef_dot", "F_sa", "F_tire")
        call(d.fmu.getRealStatus, 2)
        seen.append(("log", [(s, m) for _, s, m in d.log]))
    return seen


def test_fast_path_calls_equal_pythonfmus_path_including_errors(monkeypatch) -> None:
    """Values, statuses (a discarded step), the status inquiries and the log lines of a
    session are those of pythonfmu's path, in the same order; after fmi2Reset the new
    slave is served (and the status inquiries are those of a fresh instance)."""
    fmu = build_all(DEFAULT_OUT, models=["QuarterCar"])["QuarterCar"]
    fast = _session(fmu, monkeypatch, True)
    slow = _session(fmu, monkeypatch, False)
    assert fast == slow
    log = fast[-1][1]
    assert any("alpha" in m for _, m in log), log  # the rejected input was reported
    assert ("ok", "nan") in fast and ("ok", False) in fast  # the status after the reset
    assert fast[-2] == ("ok", 0.003), fast[-8:]  # three steps after the reset


def test_an_exception_escaping_do_step_is_an_error_with_its_text(monkeypatch) -> None:
    """do_step never lets an Exception out; a BaseException (here SystemExit) still
    could. On the fast path it is fmi2Error with the exception's text in the log, and the
    instance stays usable (its Python objects are intact); pythonfmu's path would return
    fmi2Fatal and lose the instance (docs/fmus.md, FMI hardening)."""
    from fmpy.fmi1 import FMICallException

    from tests.fmu_driver import Driver

    monkeypatch.delenv("SFTC_NO_FAST_PATH", raising=False)
    fmu = build_all(DEFAULT_OUT, models=["QuarterCar"])["QuarterCar"]
    with Driver(fmu) as d:
        d.set(zr=0.0, zr_dot=0.0, F_req=0.0, alpha=1.0)
        d.step(1e-3)
        bases = [m for name, m in sys.modules.items()
                 if name.startswith("sftc_quartercar_") and name.endswith(".slaves.base")]
        assert bases

        def explode(self, t, h):
            raise SystemExit("injected")
        for m in bases:
            monkeypatch.setattr(m.FtcSlave, "_commit_step", explode)
        with pytest.raises(FMICallException) as e:
            d.fmu.doStep(d.t, 1e-3)
        assert e.value.status == 3  # fmi2Error, not fmi2Fatal
        assert any("injected" in msg and "do_step" in msg for _, _, msg in d.log), d.log
        monkeypatch.undo()
        d.step(1e-3)  # usable again
        assert d.get("zs")[0] == 0.0


@pytest.mark.parametrize("spoil", ["a list for a tuple", "a missing attribute"])
def test_an_offer_the_loader_cannot_read_leaves_every_call_to_pythonfmu(monkeypatch,
                                                                         spoil) -> None:
    """The loader reads the offer's attributes by name and checks their types: an offer
    it cannot read is not adopted, and pythonfmu's path serves the same session."""
    import dataclasses

    fmu = build_all(DEFAULT_OUT, models=["QuarterCar"])["QuarterCar"]
    slow = _session(fmu, monkeypatch, False)  # the FMU's modules are loaded now
    bases = [m for name, m in sys.modules.items()
             if name.startswith("sftc_quartercar_") and name.endswith(".slaves.base")]
    assert bases
    for m in bases:
        good = m.FtcSlave._fast_path_offer

        def spoilt(self, _good=good):
            offer = _good(self)
            if spoil == "a missing attribute":
                return {f.name: getattr(offer, f.name) for f in dataclasses.fields(offer)}
            return dataclasses.replace(offer, output_vrs=list(offer.output_vrs))
        monkeypatch.setattr(m.FtcSlave, "_fast_path_offer", spoilt)
    calls = _count_python_calls(monkeypatch)
    assert _session(fmu, monkeypatch, True) == slow
    assert calls["get_real"] > 10 and calls["set_real"] > 5, calls  # pythonfmu's path
