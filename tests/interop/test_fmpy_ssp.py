"""fmpy 0.3.32's own SSP runner, ``fmpy.ssp.simulation.simulate_ssp``, on our archives.

What it does (fmpy/ssp/simulation.py): Jacobi, every FMU steps with the inputs of the
previous point, outputs read right after each FMU's own doStep, then every connection
transferred once; the row labelled ``t`` holds the values after the step from ``t`` (so
our row ``k + 1``), the last row is ``stop - h``; no parameter set unless one is passed.

Tolerance against our Jacobi master: 1e-9 on zs, zdef (m) and alpha_hat (seen 1.3e-14 m,
9e-13). Feed-through outputs differ by design: fmpy records controller.F_req as read
right after the controller's step (the value the plant then receives), our master after
the propagation, from the controller's new inputs; fmpy's value is our plant.F_req input.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import get_connections, read_ssd

from master.interop import hosts as interop
from master.interop import ssp

pytestmark = pytest.mark.interop

SIGNALS = ["plant.zs", "plant.zdef", "estimator.alpha_hat", "controller.F_req",
           "plant.F_req"]


@pytest.fixture(scope="module")
def archives(fmu_dir: Path, tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("fmpy_ssp")
    return {"bump_ftc": ssp.export("bump", "ftc", out / "bump_ftc.ssp", fmu_dir),
            "bump_nominal": ssp.export("bump", "nominal", out / "bump_nominal.ssp", fmu_dir),
            "passive": ssp.export("passive", "ftc", out / "passive.ssp", fmu_dir)}


def test_the_documented_call_matches_our_jacobi(archives):
    path = archives["bump_ftc"]
    res = simulate_ssp(str(path), stop_time=6, step_size=1e-3,
                       parameter_set=ssp.fmpy_parameter_set(path))
    ours = interop.run_ours(path, SIGNALS, algorithm="jacobi")
    n = len(res)
    assert n == 6000 and abs(res["time"][-1] - 5.999) < 1e-9
    for s in ("plant.zs", "plant.zdef", "estimator.alpha_hat"):
        assert np.max(np.abs(res[s] - ours[s][1:n + 1])) <= 1e-9, s
    # the controller holds its request (no feed-through): fmpy's controller.F_req is ours
    # and what our plant received
    scale = float(np.max(np.abs(ours["plant.F_req"])))
    for col in ("controller.F_req", "plant.F_req"):
        assert np.max(np.abs(res["controller.F_req"] - ours[col][1:n + 1])) <= 1e-9 * scale
    assert 0.035 < np.max(np.abs(res["plant.zs"])) < 0.045  # the leaking damper's bump


def test_the_plain_call_runs_with_the_fmus_defaults(archives):
    """fmpy applies no parameter set by default: the run completes (no discarded step),
    with the FMUs' own start values (a healthy damper here), not the archive's."""
    res = simulate_ssp(str(archives["bump_ftc"]), stop_time=6, step_size=1e-3)
    assert len(res) == 6000
    assert np.all(np.isfinite(res["plant.zs"]))


def test_no_invented_connection_for_an_unconnected_input(archives, fmu_dir, tmp_path):
    """passive: plant.F_req is unconnected; fmpy's get_connections would reuse the previous
    connection's source for a listed unconnected input, so it is not listed."""
    ssd = read_ssd(str(archives["passive"]))
    found = {(f"{a.parent.name}.{a.name}", f"{b.parent.name}.{b.name}")
             for a, b in get_connections(ssd.system)}
    system = ssp.scenario_system("passive", "ftc", fmu_dir)
    assert found == {(c.src, c.dst) for c in system.connections}
    res = simulate_ssp(str(archives["passive"]), stop_time=0.5, step_size=1e-3,
                       parameter_set=ssp.fmpy_parameter_set(archives["passive"]))
    assert np.all(np.isfinite(res["plant.zs"]))
    # and our own reader still gets the same system, start values included
    read_back, _ = ssp.read(archives["passive"], tmp_path)
    assert read_back.connections == system.connections
    for inst in system.instances:
        assert read_back.instance(inst.name).start_values == inst.start_values


def test_booleans_survive_fmpys_parameter_conversion(archives):
    """fmpy sets a Boolean parameter to ``value != 0.0``: the text "false" would be True."""
    ps = ssp.fmpy_parameter_set(archives["bump_nominal"])
    ft = [p for p in ps.parameters if p.name == "controller.fault_tolerant"]
    assert len(ft) == 1 and ft[0].value == 0.0
