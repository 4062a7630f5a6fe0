"""The typed views of the synthesis artifact (fmus/core/design.py)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from fmus.core.design import ControllerDesign, Design
from synthesis import artifact as art_io


def test_views_hold_the_documents_values():
    doc = art_io.read()
    d = Design.from_dict(doc)
    assert d.parameters.as_dict() == doc["parameters"]
    c = d.controller
    assert c.K_rho_min.shape == c.K_rho_max.shape == (len(c.state_order),)
    assert c.A_eta.shape == (6, 6) and c.B_eta.shape == (6, 5) and c.B_eta_v.shape == (6,)
    assert np.array_equal(c.A_eta, np.array(doc["controller"]["A_eta"]))
    assert c.gamma_bound == tuple(doc["controller"]["gamma_bound"])
    assert d.observer.tuning == doc["observer"]["tuning"]
    assert d.observer.sensors.tuning == doc["observer"]["sensors"]["tuning"]


def test_controller_record_round_trips():
    doc = art_io.read()
    record = ControllerDesign.from_dict(doc["controller"]).as_dict()
    assert art_io.dumps({"c": record}) == art_io.dumps({"c": doc["controller"]})


@pytest.mark.parametrize("path, key", [(("controller",), "K_rho_max"),
                                       (("observer", "sensors"), "tuning"),
                                       ((), "parameters")])
def test_a_missing_entry_is_named(path, key):
    doc = copy.deepcopy(art_io.read())
    where = doc
    for p in path:
        where = where[p]
    del where[key]
    with pytest.raises(ValueError, match=f"has no '{key}'"):
        Design.from_dict(doc)


def test_a_malformed_array_is_named():
    doc = copy.deepcopy(art_io.read())
    doc["controller"]["A_eta"] = [[1.0, "x"]]
    with pytest.raises(ValueError, match=r"controller\.A_eta is not a numeric array"):
        Design.from_dict(doc)
