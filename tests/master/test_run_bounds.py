"""Run lengths a run cannot finish are refused in one line before anything is written."""

from __future__ import annotations

import pytest

from tests.ssp_archives import cli, one_line


@pytest.mark.slow
@pytest.mark.parametrize("args, words", [
    (["--stop", "1e308"], "is inf steps: at most 1e+09"),
    (["--step", "1e-12"], "is 6e+12 steps: at most 1e+09"),
    (["--stop", "1e308", "--algorithm", "adaptive", "--rtol", "1e-3", "--atol", "1e-3"],
     "is not a finite number of h_min"),
])
def test_a_run_of_too_many_steps_is_one_line(fmu_dir, tmp_path, args, words):
    out = tmp_path / "out"
    r = cli("run", "passive", "--fmus", str(fmu_dir), "--out", str(out), "--quiet", *args)
    assert words in one_line(r)
    assert not out.exists()
