"""The realistic configuration: what the estimator and controller may read, the FMU
co-simulation against the monolithic reference, its SSP export and command line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fmus.build import ARTIFACT
from master.engine.cosim import simulate
from master.engine.slave import stderr_sink
from master.engine.system import Connection
from master.interop import ssp
from master.scenarios import SCENARIOS, bump_runs, bump_system
from synthesis.artifact import load
from synthesis.closed_loop import simulate as monolithic

QUIET = stderr_sink(min_status=3)
# what each of them may read: the sensors' measurements and each other's outputs
ALLOWED_SOURCES = {
    "sensors": {"zdef_m", "zs_ddot_m", "zus_ddot_m"},
    "controller": {"F_req"},
    "estimator": {"alpha_hat", "zs_hat", "zs_dot_hat", "zus_hat", "zus_dot_hat", "zdef_hat",
                  "zdef_dot_hat", "zt_hat"},
}


def _systems(fmu_dir: Path):
    for fault_tolerant in (False, True):
        yield bump_system(fmu_dir, 0.5, fault_tolerant, "s", "realistic")
    for run in bump_runs(fmu_dir, "realistic"):
        yield run.system
    yield from (r.system for r in SCENARIOS["rough"](fmu_dir, "realistic"))
    yield ssp.scenario_system("bump", "ftc", fmu_dir, config="realistic")


def test_estimator_and_controller_read_only_measurements_and_each_other(fmu_dir):
    for system in _systems(fmu_dir):
        names = [i.name for i in system.instances]
        if "estimator" not in names:
            continue  # the passive baselines: a damper senses nothing
        assert "sensors" in names
        assert system.instance("estimator").start_values["mode"] == 2
        fed = {}
        for c in system.connections:
            d_inst, d_var = Connection.split(c.dst)
            s_inst, s_var = Connection.split(c.src)
            if d_inst in ("estimator", "controller"):
                assert s_var in ALLOWED_SOURCES.get(s_inst, set()), (system.name, c)
                fed.setdefault(d_inst, set()).add(d_var)
            if d_inst == "sensors":
                assert s_inst == "plant", c  # the sensors measure the plant, nothing else
        assert fed["estimator"] == {"zdef_m", "zs_ddot_m", "zus_ddot_m", "F_req"}
        # the controller: the three measurements (its own observer) and alpha_hat
        assert fed["controller"] == {"zdef_m", "zs_ddot_m", "zus_ddot_m", "alpha_hat"}
        assert system.instance("controller").start_values["measurements"] == 2


def test_paper_configuration_is_unchanged(fmu_dir):
    system = bump_system(fmu_dir, 0.5, True, "p")
    assert [i.name for i in system.instances] == ["plant", "estimator", "controller", "road",
                                                  "fault"]
    assert system.instance("estimator").start_values == {}
    assert system.instance("controller").start_values["measurements"] == 1
    sources = {Connection.split(c.src)[0] for c in system.connections
               if c.dst.startswith(("estimator.", "controller."))}
    # the paper's state feedback: the plant's true state and the road height (zt = zus - zr)
    assert sources == {"plant", "road", "estimator", "controller"}


def test_unknown_config_is_refused(fmu_dir):
    with pytest.raises(ValueError, match="config"):
        bump_system(fmu_dir, 0.5, True, "x", "lab")
    with pytest.raises(ssp.SspError, match="config"):
        ssp.scenario_system("bump", "ftc", fmu_dir, config="lab")


@pytest.mark.parametrize("mode", ["ftc", "nominal"])
def test_fmus_reproduce_the_monolithic_realistic_loop(fmu_dir, mode):
    """Same cores, same step, same Gauss-Seidel order (plant, sensors, estimator,
    controller, road, fault): the FMUs reproduce closed_loop's realistic configuration."""
    res = simulate(bump_system(fmu_dir, 0.5, mode == "ftc", mode, "realistic"), 3.0, 1e-3,
                   sink=QUIET)
    ref = monolithic(load(ARTIFACT), alpha=0.5, mode=mode, h=1e-3,
                     t_end=3.0, config="realistic", road={})
    for col, key in (("plant.zs", "zs"), ("plant.zdef", "zdef"),
                     ("estimator.alpha_hat", "alpha_hat"), ("controller.F_req", "F_req"),
                     ("controller.zdef_hat", "zdef_ctrl"),
                     ("controller.zs_dot_hat", "zs_dot_ctrl"),
                     ("estimator.zdef_dot_hat", "zdef_dot_hat"),
                     ("estimator.zs_dot_hat", "zs_dot_hat"), ("estimator.zt_hat", "zt_hat"),
                     ("estimator.ms_hat", "ms_hat")):
        np.testing.assert_allclose(res[col], ref[key], rtol=1e-9, atol=1e-9, err_msg=col)
    assert abs(ref["alpha_hat"][-1] - 0.5) < 0.05  # the fault is seen in both modes


def test_realistic_ssp_round_trip_and_run(fmu_dir, tmp_path):
    path = ssp.export("bump", "ftc", tmp_path / "r.ssp", fmu_dir, config="realistic")
    original = ssp.scenario_system("bump", "ftc", fmu_dir, config="realistic")
    system, _ = ssp.read(path, tmp_path / "x")
    assert [(i.name, i.start_values) for i in system.instances] == \
        [(i.name, i.start_values) for i in original.instances]
    assert system.connections == original.connections
    ref = simulate(original, 1.5, 1e-3, sink=QUIET)
    res = ssp.simulate_file(path, stop=1.5, sink=QUIET)
    np.testing.assert_array_equal(res["estimator.alpha_hat"], ref["estimator.alpha_hat"])


def test_export_ssp_config_realistic_on_the_command_line(tmp_path, fmu_dir):
    r = subprocess.run([sys.executable, "-m", "master", "export-ssp", "bump", "--config",
                        "realistic", "--fmus", str(fmu_dir)], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "results" / "ssp" / "bump_ftc_realistic.ssp").is_file()
