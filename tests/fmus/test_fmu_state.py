"""FMU state: get/set and serialize/deserialize restore every hidden state bit-identically."""

from __future__ import annotations

import math

import pytest
from fmpy import read_model_description

from fmus.build import SPECS
from tests.fmu_driver import Driver

H = 1e-3


def _drive(d: Driver, inputs, k: int) -> None:
    """Deterministic, exciting inputs inside each input's declared range."""
    values = {}
    for i, v in enumerate(inputs):
        lo = float(v.min) if v.min is not None else -1.0
        hi = float(v.max) if v.max is not None else 1.0
        span = min(hi - lo, 0.1 if v.unit in ("m", "m/s") else 2e3 if v.unit == "N" else 1.0)
        mid = 0.5 * (lo + hi) if v.unit == "1" else 0.0
        values[v.name] = mid + 0.4 * span * math.sin(0.013 * k * (i + 1) + i)
    if values:
        d.set(**values)


def _run(d: Driver, inputs, outputs, k0: int, k1: int) -> list[list[float]]:
    rows = []
    for k in range(k0, k1):
        _drive(d, inputs, k)
        d.step(H)
        rows.append(d.get(*outputs))
    return rows


STARTS = {"QuarterCar": {"alpha": 0.6},  # a leaking damper; a fault that switches
          "FaultProfile": {"shape": 4, "alpha1": 0.5, "period": 0.3}}
# every FMU with its default parameters (above), and the estimator's sensors mode too
CASES = [(s.model, STARTS.get(s.model, {})) for s in SPECS] + [("FafeEstimator", {"mode": 2})]


@pytest.mark.parametrize("model, starts", CASES, ids=[f"{m}{'-' + str(s) if s else ''}"
                                                      for m, s in CASES])
def test_save_restore_is_bit_identical(fmu_dir, model, starts):
    path = fmu_dir / f"{model}.fmu"
    md = read_model_description(str(path))
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    with Driver(path, starts) as d:
        _run(d, inputs, outputs, 0, 700)  # t1 = 0.7 s
        state = d.fmu.getFMUstate()
        blob = d.fmu.serializeFMUstate(state)
        t1 = d.t
        first = _run(d, inputs, outputs, 700, 1400)  # to t2
        d.fmu.setFMUstate(state)
        d.t = t1
        again = _run(d, inputs, outputs, 700, 1400)
        assert again == first  # bit-identical floats
        d.fmu.freeFMUstate(state)
    with Driver(path, starts, name="restored") as d2:
        restored = d2.fmu.deSerializeFMUstate(blob)
        d2.fmu.setFMUstate(restored)
        d2.t = t1
        assert _run(d2, inputs, outputs, 700, 1400) == first
        d2.fmu.freeFMUstate(restored)
    assert any(abs(a - b) > 0 for a, b in zip(first[0], first[-1]))  # the FMU really moved


# -- a state of another instance: computed with the parameters it carries -----------------

OTHER = [("QuarterCar", {"ms": 400.0, "alpha": 0.6}),
         ("RoadProfile", {"speed": 50.0, "bump_start": 0.2}),
         ("LpvFtcController", {"mu": 80.0})]


@pytest.mark.parametrize("model, starts", OTHER, ids=[m for m, _ in OTHER])
def test_a_state_of_another_instance_runs_with_its_parameters(fmu_dir, model, starts):
    path = fmu_dir / f"{model}.fmu"
    md = read_model_description(str(path))
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    with Driver(path, starts, name="source") as a:
        _run(a, inputs, outputs, 0, 300)
        blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        t1 = a.t
        first = _run(a, inputs, outputs, 300, 600)
    with Driver(path, name="other") as b:  # default parameters
        _run(b, inputs, outputs, 0, 50)
        own = _run(b, inputs, outputs, 50, 60)
        state = b.fmu.deSerializeFMUstate(blob)
        b.fmu.setFMUstate(state)
        b.t = t1
        assert _run(b, inputs, outputs, 300, 600) == first  # bit-identical
        b.fmu.freeFMUstate(state)
    assert own != first[:10]


def test_a_state_with_a_parameter_out_of_range_is_refused_and_changes_nothing(fmu_dir):
    import json

    from fmpy.fmi1 import FMICallException

    path = fmu_dir / "QuarterCar.fmu"
    md = read_model_description(str(path))
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    with Driver(path) as d:
        _run(d, inputs, outputs, 0, 100)
        state = d.fmu.getFMUstate()
        forged = json.loads(bytes(d.fmu.serializeFMUstate(state)))
        forged["variables"]["ms"] = -5.0
        d.fmu.freeFMUstate(state)
        with Driver(path, name="twin") as twin:
            _run(twin, inputs, outputs, 0, 100)
            expected = _run(twin, inputs, outputs, 100, 200)
        bad = d.fmu.deSerializeFMUstate(json.dumps(forged).encode())
        with pytest.raises(FMICallException):
            d.fmu.setFMUstate(bad)
        d.fmu.freeFMUstate(bad)
        errors = [m for _, status, m in d.log if status >= 3]
        assert any("ms = -5.0 is outside the allowed range [1e-06, inf] kg" in m
                   for m in errors), errors
        assert _run(d, inputs, outputs, 100, 200) == expected  # as if nothing happened
