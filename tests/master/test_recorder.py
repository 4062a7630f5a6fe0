"""Memory bounded by the output, not by the run length: the recorder allocates per chunk and
an output interval streams the CSV."""

from __future__ import annotations

import pytest

from fmus.errors import MasterError
from master.engine.cosim import simulate
from master.engine.results import read_csv
from master.scenarios import passive_system
from tests.ssp_archives import cli

QUIET = {"sink": lambda *a: None}


# -- memory bounded by the output, not by the run length ------------------------------------

def test_recorder_allocates_nothing_for_the_whole_run_up_front(fmu_dir):
    """--stop 1e9 used to allocate a table for 1e12 steps up front (MemoryError; now more
    than 1e9 steps are refused); the recorder grows by chunks: a run of 1e9 steps (the
    most allowed), interrupted after 50 ms, kept only what it recorded."""
    system = passive_system(fmu_dir, 1.0)

    def stop_soon(t, _stop):
        if t > 0.05:
            raise KeyboardInterrupt

    with pytest.raises(MasterError, match="interrupted") as e:
        simulate(system, 1e6, 1e-3, progress=stop_soon, **QUIET)
    part = e.value.result
    assert 50 <= len(part.data) <= 52 and part.metadata["rows"] == len(part.data)


def test_simulate_streams_the_csv_with_an_output_interval(passive_ssp, tmp_path):
    out = tmp_path / "s.csv"
    r = cli("simulate", str(passive_ssp), "--stop", "30", "--output-interval", "0.01", "--out",
             str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    res = read_csv(out)
    assert res.complete and len(res.data) == 3001 and res.metadata["rows"] == 3001
    assert res["time"][-1] == pytest.approx(30.0)
