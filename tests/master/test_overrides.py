"""``--set INSTANCE.VAR=VALUE`` on run and export-ssp (master/scenarios/overrides.py)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from master.app.cli import main
from master.engine.results import read_csv
from master.interop import ssp
from master.scenarios import bump_runs, overrides, passive_runs
from master.scenarios.systems import bump_realistic_runs


def _errors(capsys, *argv) -> str:
    """Run the CLI in-process; it must fail with exactly one line on stderr."""
    code = main(list(argv))
    err = capsys.readouterr().err.strip()
    assert code != 0
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize("assignment, words", [
    ("road.sped=3", ["road.sped", "no parameter or input 'sped'", "speed"]),
    ("rod.speed=3", ["no instance 'rod'", "road"]),
    ("road.speed=fast", ["not a Real", "road.speed is a Real (km/h) in [1e-06, inf)"]),
    ("road.speed=0_5", ["not a Real"]),
    ("road.speed=true", ["not a Real"]),
    ("road.speed=nan", ["not a Real"]),
    ("road.speed=inf", ["not a Real"]),
    ("road.speed=-5", ["out of range", "[1e-06, inf)"]),
    ("fault.alpha0=1.5", ["out of range", "fault.alpha0 is a Real (dimensionless) in [0, 1]"]),
    ("fault.shape=2.0", ["not an Integer", "fault.shape is an Integer in [1, 4]"]),
    ("fault.shape=5", ["out of range", "[1, 4]"]),
    ("road.seed=2147483648", ["out of range", "road.seed is an Integer in [0, 2147483647]"]),
    ("controller.fault_tolerant=1", ["not a Boolean", "true or false"]),
    ("plant.zs=0.1", ["an output of QuarterCar", "takes no start value"]),
    ("plant.ms=0", ["out of range", "plant.ms is a Real (kg) in [1e-06, inf)"]),
    ("plant.kt=0", ["out of range", "plant.kt is a Real (N/m) in [1e-06, inf)"]),
    ("plant.alpha=0.5", ["connected to fault.alpha"]),
    ("road.speed", ["expected INSTANCE.VARIABLE=VALUE"]),
    ("speed=3", ["expected INSTANCE.VARIABLE=VALUE"]),
])
def test_run_refuses_bad_names_and_values_in_one_line(capsys, tmp_path, fmu_dir, assignment,
                                                      words):
    err = _errors(capsys, "run", "bump", "--fmus", str(fmu_dir), "--out", str(tmp_path),
                  "--quiet", "--set", assignment)
    for w in words:
        assert w in err, err
    hint = "('semiactive-ftc describe bump' lists what --set can set)"
    assert err.endswith(hint) == (assignment in ("road.sped=3", "rod.speed=3")), err
    assert not list(tmp_path.iterdir()), "nothing may run before the check"


def test_export_ssp_refuses_bad_names_and_values_in_one_line(capsys, tmp_path, fmu_dir):
    out = tmp_path / "x.ssp"
    err = _errors(capsys, "export-ssp", "bump", "--fmus", str(fmu_dir), "--out", str(out),
                  "--set", "estimator.gama=1")
    assert "estimator has no parameter or input 'gama'" in err and "gamma" in err
    err = _errors(capsys, "export-ssp", "passive", "--fmus", str(fmu_dir), "--out", str(out),
                  "--set", "road.road_class=9")
    assert "road.road_class is an Integer in [1, 8]" in err
    assert not out.exists()


def test_typed_values_from_a_spec_are_strict(fmu_dir):
    systems = [r.system for r in bump_runs(fmu_dir)]
    ok = overrides.resolve({"road.speed": 50, "road.seed": 7, "controller.fault_tolerant":
                            False, "road.bump_height": 0.06}, systems)
    assert ok == {"road.speed": 50.0, "road.seed": 7, "controller.fault_tolerant": False,
                  "road.bump_height": 0.06}
    assert isinstance(ok["road.speed"], float)
    for ref, value, why in [("road.speed", True, "not a Real"),
                            ("road.speed", "50", "a string"),
                            ("controller.fault_tolerant", "true", "a string"),
                            ("road.seed", 7.0, "not an Integer"),
                            ("road.seed", True, "not an Integer"),
                            ("controller.fault_tolerant", 1, "not a Boolean"),
                            ("road.speed", [50], "not a Real")]:
        with pytest.raises(overrides.OverrideError, match=why):
            overrides.resolve({ref: value}, systems)


@pytest.mark.slow
def test_run_set_changes_the_run(tmp_path, fmu_dir):
    """passive c_min is linear (F = alpha c_min zdef_dot): twice the bump height gives
    exactly twice the peaks; the fault level set replaces the leaking run's alpha, the
    healthy run stays healthy unless it is named (``RUN:`` or a pattern)."""
    for name, extra in (("a", []), ("b", ["--set", "road.bump_height=0.06"]),
                        ("c", ["--set", "fault.alpha0=0.8"]),
                        ("d", ["--set", "*:fault.alpha0=0.8"]),
                        ("e", ["--set", "passive_cmin_healthy:fault.alpha0=0.9"])):
        assert main(["run", "passive", "--fmus", str(fmu_dir), "--out", str(tmp_path / name),
                     "--quiet", "--stop", "3", *extra]) == 0
    a = json.loads((tmp_path / "a" / "metrics.json").read_text())["runs"]
    b = json.loads((tmp_path / "b" / "metrics.json").read_text())["runs"]
    for run in ("passive_cmin", "passive_cmin_healthy"):
        for key in ("peak_zs", "peak_zus", "peak_zdef", "rms_zs_ddot"):
            assert b[run][key] == pytest.approx(2 * a[run][key], rel=1e-9)
    def alpha(folder: str, run: str) -> set[float]:
        return set(read_csv(tmp_path / folder / f"{run}.csv")["fault.alpha"].tolist())

    assert alpha("c", "passive_cmin") == {0.8} and alpha("c", "passive_cmin_healthy") == {1.0}
    assert alpha("d", "passive_cmin") == alpha("d", "passive_cmin_healthy") == {0.8}
    assert alpha("e", "passive_cmin") == {0.5} and alpha("e", "passive_cmin_healthy") == {0.9}
    meta = json.loads((tmp_path / "c" / "passive_cmin_healthy.json").read_text())
    assert meta["overrides"] == {} and meta["overrides_given"] == ["fault.alpha0=0.8"]


def test_set_addressed_to_runs_is_checked_against_them(capsys, tmp_path, fmu_dir):
    err = _errors(capsys, "run", "passive", "--fmus", str(fmu_dir), "--out", str(tmp_path),
                  "--quiet", "--set", "passive_healthy:fault.alpha0=0.9")
    assert "no run 'passive_healthy'" in err and "passive_cmin_healthy" in err
    err = _errors(capsys, "run", "bump", "--fmus", str(fmu_dir), "--out", str(tmp_path),
                  "--quiet", "--set", "passive_c0:controller.mu=3")
    assert "controller has no parameter or input 'mu'" in err
    assert not list(tmp_path.iterdir())


def test_run_set_applies_to_every_run_that_has_the_instance(fmu_dir):
    runs = bump_runs(fmu_dir)
    got = overrides.apply_to_runs(runs, ["controller.mu=80", "road.speed=45"])
    assert got == {"controller.mu": 80.0, "road.speed": 45.0}
    for r in runs:
        assert r.system.instance("road").start_values["speed"] == 45.0
        assert r.overrides.get("road.speed") == 45.0
        ctrl = [i for i in r.system.instances if i.name == "controller"]
        lpv = ctrl and ctrl[0].fmu.name == "LpvFtcController.fmu"
        assert (ctrl[0].start_values.get("mu") == 80.0) if lpv else \
            (not ctrl or "mu" not in ctrl[0].start_values)
    with pytest.raises(overrides.OverrideError, match="no instance 'controller'"):
        overrides.apply_to_runs(passive_runs(fmu_dir), ["controller.c=3000"])


def test_healthy_runs_keep_their_fault_unless_named(fmu_dir):
    runs = bump_runs(fmu_dir)
    overrides.apply_to_runs(runs, ["fault.shape=2", "fault.alpha1=0.3",
                                   "ftc_healthy:fault.alpha0=0.95"])
    for r in runs:
        fault = r.system.instance("fault").start_values
        if r.name.endswith("_healthy"):
            assert fault["shape"] == 1 and r.alpha == (0.95 if r.name == "ftc_healthy" else 1)
            assert r.label.endswith("alpha = 0.95" if r.name == "ftc_healthy" else "alpha = 1")
        else:
            assert fault["shape"] == 2 and r.alpha != r.alpha  # a step: not constant
            assert r.label.endswith("alpha 0.5 -> 0.3 at 0 s"), r.label


def test_export_ssp_writes_the_set_values(tmp_path, fmu_dir):
    out = tmp_path / "bump.ssp"
    r = subprocess.run([sys.executable, "-m", "master", "export-ssp", "bump", "--fmus",
                        str(fmu_dir), "--out", str(out), "--set", "road.speed=72.5",
                        "--set", "fault.shape=2", "--set", "controller.fault_tolerant=false"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    system, _ = ssp.read(out, tmp_path / "unpacked")
    assert system.instance("road").start_values["speed"] == 72.5
    assert system.instance("fault").start_values["shape"] == 2
    assert system.instance("controller").start_values["fault_tolerant"] is False


def test_a_declared_sensor_is_set_once_per_system(fmu_dir):
    """sensors.sigma_* / q_* are the declared sensors: the estimator and the controller take
    the same value, unless their own is set too (then they are told otherwise)."""
    runs = bump_realistic_runs(fmu_dir)
    overrides.apply_to_runs(runs, ["sensors.sigma_zdef=0.0003", "sensors.q_zs_ddot=0.01",
                                   "controller.sigma_zdef=0.0005"])
    for r in runs:
        starts = {i.name: i.start_values for i in r.system.instances}
        if "sensors" not in starts:  # a passive run: nothing to declare
            continue
        assert starts["sensors"]["sigma_zdef"] == starts["estimator"]["sigma_zdef"] == 3e-4
        assert starts["controller"]["sigma_zdef"] == 5e-4
        assert (starts["sensors"]["q_zs_ddot"] == starts["estimator"]["q_zs_ddot"]
                == starts["controller"]["q_zs_ddot"] == 0.01)
    assert overrides.with_ties({"sensors.noise_factor": 2.0}) == {"sensors.noise_factor": 2.0}


def test_export_ssp_declares_the_sensors_on_all_three(tmp_path, fmu_dir):
    out = tmp_path / "bump.ssp"
    r = subprocess.run([sys.executable, "-m", "master", "export-ssp", "bump", "--config",
                        "realistic", "--fmus", str(fmu_dir), "--out", str(out), "--set",
                        "sensors.sigma_zdef=0.0003"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    system, _ = ssp.read(out, tmp_path / "unpacked")
    assert [system.instance(n).start_values["sigma_zdef"]
            for n in ("sensors", "estimator", "controller")] == [3e-4] * 3
