"""What the master refuses or resolves in a system before it runs: algebraic loops (refused,
or iterated on request), start values of the wrong type or range, outputs that would
overwrite an input or each other."""

from __future__ import annotations

import os
import zipfile

import numpy as np
import pytest

from fmus.errors import MasterError
from master.engine.cosim import simulate
from master.interop import ssp
from tests.ssp_archives import cli, one_line, rewrite

QUIET = {"sink": lambda *a: None}


# -- algebraic loops -------------------------------------------------------------------------

LOOP = ('startElement="plant" startConnector="zdef_dot" endElement="controller"',
        'startElement="plant" startConnector="F_sa" endElement="controller"')
SELF_LOOP = ('startElement="plant" startConnector="zdef_dot" endElement="controller"',
             'startElement="controller" startConnector="F_req" endElement="controller"')


@pytest.mark.parametrize("edit, cycle", [
    (LOOP, "controller.F_req -> plant.F_req -> plant.F_sa -> controller.zdef_dot -> "
           "controller.F_req"),
    (SELF_LOOP, "controller.F_req -> controller.zdef_dot -> controller.F_req"),
])
def test_algebraic_loop_is_refused_naming_the_cycle(passive_ssp, tmp_path, edit, cycle):
    bad = rewrite(passive_ssp, tmp_path / "loop.ssp", lambda s: s.replace(*edit))
    line = one_line(cli("simulate", str(bad), "--quiet"))
    assert "algebraic loop" in line and cycle in line and "--iterate-loops" in line
    assert not (tmp_path / "loop.csv").exists()


def test_algebraic_loop_iterated_on_request_agrees_with_its_sources(passive_ssp, tmp_path):
    """A contracting loop (F_req = 1e-3 F_sa), iterated at every communication point:
    every recorded connected input equals its source output at the same time."""
    bad = rewrite(passive_ssp, tmp_path / "loop.ssp", lambda s: s.replace(*LOOP).replace(
        '<ssv:Real value="2850.0" />', '<ssv:Real value="0.001" />').replace(
        '<ssv:Real value="0.03" />', '<ssv:Real value="0.003" />'))  # F_sa within zdef_dot's range
    system, _ = ssp.read(bad, tmp_path / "work")
    system.outputs.append("controller.zdef_dot")
    with pytest.raises(MasterError, match="algebraic loop"):
        simulate(system, 2.0, 1e-3, **QUIET)
    res = simulate(system, 2.0, 1e-3, loop_iterations=20, **QUIET)
    assert res.complete and "controller.F_req" in res.metadata["algebraic_loops"]
    assert np.max(np.abs(res["plant.F_sa"])) > 1.0  # the bump moves the damper
    np.testing.assert_allclose(res["controller.zdef_dot"], res["plant.F_sa"], rtol=1e-9,
                               atol=1e-9)


# -- typed, range-checked values ------------------------------------------------------------

@pytest.mark.parametrize("old, new, text", [
    ('<ssv:Real value="2850.0" />', '<ssv:Real value="0_5" />',
     "component 'controller', parameter 'c': '0_5' is not a Real"),
    ('<ssv:Real value="2850.0" />', '<ssv:Boolean value="true" />',
     "controller.c (Real): True is not a Real"),
    ('<ssv:Real value="2850.0" />', '<ssv:String value="2850" />',
     "controller.c (Real): '2850' is a String, not a Real"),
    ('<ssv:Integer value="1" />', '<ssv:Integer value="4294967297" />',
     "component 'fault', parameter 'shape': 4294967297 is outside the Integer (int32) range"),
    ('<ssv:Real value="0.03" />', '<ssv:Real value="1e999" />',
     "component 'road', parameter 'bump_height': '1e999' overflows a Real"),
    ('<ssv:Real value="30.0" />', '<ssv:Real value="-30" />',
     "road.speed = -30.0 is outside its declared range [1e-06, inf] km/h"),
])
@pytest.mark.slow
def test_start_values_are_typed_and_range_checked(passive_ssp, tmp_path, old, new, text):
    bad = rewrite(passive_ssp, tmp_path / "v.ssp", lambda s: s.replace(old, new, 1))
    line = one_line(cli("simulate", str(bad), "--quiet"))
    assert text in line, line


# -- outputs that would overwrite an input or each other -------------------------------------

def test_simulate_output_clashes_are_refused_before_the_run(passive_ssp, tmp_path):
    r = cli("simulate", str(passive_ssp), "--out", str(tmp_path / "r.json"), "--quiet")
    assert "the result is a CSV" in one_line(r)
    r = cli("simulate", str(passive_ssp), "--out", str(passive_ssp), "--quiet")
    assert "the result is a CSV" in one_line(r) and zipfile.is_zipfile(passive_ssp)
    # an SSD named *.json: its default output's metadata would replace it
    with zipfile.ZipFile(passive_ssp) as z:
        z.extractall(tmp_path / "unpacked")
    ssd = tmp_path / "unpacked" / "sys.json"
    os.replace(tmp_path / "unpacked" / ssp.SSD_NAME, ssd)
    before = ssd.read_bytes()
    line = one_line(cli("simulate", str(ssd), "--quiet"))
    assert "would overwrite the input" in line and ssd.read_bytes() == before
