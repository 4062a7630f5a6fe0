"""The declaration API of the FMU classes (fmus/slaves/): what a class declares is checked
when the class is defined, so a class the loader's fast path would serve wrongly cannot
exist."""

from __future__ import annotations

import math

import pytest

from fmus.build import ARTIFACT
from fmus.slaves.base import FtcSlave, SetHook, Var
from fmus.slaves.quarter_car import QuarterCarSlave

_VARS = (Var("u", "input", "1", "an input", 0.0), Var("y", "output", "1", "an output"))


@pytest.mark.parametrize("method", ["get_real", "set_real"])
def test_a_class_cannot_override_what_the_loader_serves(method) -> None:
    with pytest.raises(TypeError, match=f"defines {method}.*ON_SET"):
        type("Bad", (FtcSlave,), {"VARIABLES": _VARS, method: lambda self, *a: None})


@pytest.mark.parametrize("hook", [SetHook(("y",), "_configure"),  # an output
                                  SetHook(("u",), "no_such_method")])
def test_a_set_hook_names_real_inputs_and_a_method(hook) -> None:
    with pytest.raises(TypeError, match="ON_SET"):
        type("Bad", (FtcSlave,), {"VARIABLES": _VARS, "ON_SET": hook})


def test_a_class_without_compute_outputs_reports_nan_and_names_it() -> None:
    cls = type("NoOutputs", (FtcSlave,), {"VARIABLES": _VARS,
                                          "_advance": lambda self, t, h: None})
    s = cls(instance_name="n", resources=str(ARTIFACT.parent))
    assert math.isnan(s.get_real([1])[0])
    assert any("does not define compute_outputs" in m.msg for m in s.log_queue)


def test_the_plants_set_hook_restarts_its_road_on_every_path() -> None:
    """set_real calls the declared hook after a road input is set, not after others."""
    s = QuarterCarSlave(instance_name="q", resources=str(ARTIFACT.parent))
    vr = {v.name: k for k, v in s.vars.items()}
    for names, restarted in ((["F_req", "alpha"], False), (["zr"], True),
                             (["F_req", "zr_dot"], True)):
        s.core.road_age = 0.5
        s.set_real([vr[n] for n in names], [0.0] * len(names))
        assert (s.core.road_age == 0.0) is restarted, names
    s.core.road_age = 0.5
    s.set_real([vr["zr"], 10**6], [0.5, 0.0])  # an unknown reference: nothing is set
    assert s.core.road_age == 0.5 and s.zr == 0.0


def test_the_offer_names_what_the_loader_reads() -> None:
    s = QuarterCarSlave(instance_name="q", resources=str(ARTIFACT.parent))
    offer = s._fast_path_offer()
    vr = {v.name: k for k, v in s.vars.items()}
    assert offer.namespace is s.__dict__ and offer.cache_key in s.__dict__
    assert offer.output_vrs == tuple(vr[v.name] for v in s.VARIABLES
                                     if v.causality == "output")
    assert sorted(offer.input_names.values()) == ["F_req", "alpha", "zr", "zr_dot"]
    assert offer.on_set_vrs == tuple(sorted((vr["zr"], vr["zr_dot"])))
    assert offer.log_queue is s.log_queue
