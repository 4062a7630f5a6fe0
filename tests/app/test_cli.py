"""The console script, run as a user would."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from master.engine.results import read_csv
from tests.processes import wait_cpu


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "master", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


@pytest.mark.slow
def test_run_passive_writes_csv_metrics_and_plot(tmp_path, fmu_dir):
    out = tmp_path / "passive"
    r = _cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--quiet")
    assert r.returncode == 0, r.stderr
    assert str(out) in r.stdout
    for name in ("passive_cmin.csv", "passive_cmin_healthy.csv", "metrics.json", "metrics.md",
                 "passive.png"):
        assert (out / name).is_file(), name
    m = json.loads((out / "metrics.json").read_text())["runs"]
    assert m["passive_cmin"]["peak_zdef"] > m["passive_cmin_healthy"]["peak_zdef"]
    res = read_csv(out / "passive_cmin.csv")
    assert res.names[0] == "time" and "plant.zs" in res.names and res.complete


@pytest.mark.parametrize("option, value", [("--step", "-1"), ("--step", "0"),
                                           ("--stop", "nan"), ("--stop", "-1"),
                                           ("--iterate-loops", "-5")])
def test_bad_step_stop_or_passes_are_refused_before_anything_runs(tmp_path, fmu_dir, option,
                                                                   value):
    r = _cli("run", "passive", "--out", str(tmp_path / "out"), "--fmus", str(fmu_dir),
             option, value, "--quiet")
    assert r.returncode == 2 and f"argument {option}: '{value}' is not allowed" in r.stderr
    assert "Traceback" not in r.stderr
    assert not list(tmp_path.iterdir())  # no result folder, no lock, nothing written


@pytest.mark.parametrize("value", ["2", "-0.1", "nan", "x"])
def test_convergence_refuses_an_efficiency_outside_0_1_naming_the_option(tmp_path, value):
    r = _cli("convergence", "--alpha", value, "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and f"argument --alpha: '{value}' is not allowed" in r.stderr
    assert "fault.alpha0" not in r.stderr and not list(tmp_path.iterdir())


@pytest.mark.slow
def test_same_command_twice_gives_byte_identical_csvs(tmp_path, fmu_dir):
    for name in ("a", "b"):
        r = _cli("run", "passive", "--out", str(tmp_path / name), "--fmus", str(fmu_dir),
                 "--quiet", "--stop", "2")
        assert r.returncode == 0, r.stderr
    for csv in ("passive_cmin.csv", "passive_cmin_healthy.csv"):
        assert (tmp_path / "a" / csv).read_bytes() == (tmp_path / "b" / csv).read_bytes()


@pytest.mark.slow
def test_help_on_every_subcommand():
    for sub in ([], ["build"], ["run"], ["synthesize"], ["convergence"], ["export-ssp"],
                ["simulate"], ["host-env"], ["cross-check"]):
        r = _cli(*sub, "--help")
        assert r.returncode == 0 and "usage" in r.stdout


def test_every_subcommand_help_opens_with_a_description():
    import argparse

    from master.app.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert {"build", "cross-check", "host-env", "convergence", "docs"} <= set(sub.choices)
    for name, p in sub.choices.items():
        assert p.description and len(p.description) > 20, name
        usage, _, rest = p.format_help().partition("\n\n")
        assert rest.split("\n\n")[0].strip()[:15] == p.description[:15], name


def test_build_help_names_every_fmu():
    from fmus.build import SPECS

    text = " ".join(_cli("build", "--help").stdout.split())
    assert all(spec.model in text for spec in SPECS), text


def test_output_read_only_in_part_is_no_error(fmu_dir):
    """``semiactive-ftc order bump | head -1``: the reader closes the pipe; no message."""
    r = subprocess.run(f"{sys.executable} -m master order bump --fmus {fmu_dir} | head -1",
                       shell=True, capture_output=True, text=True, timeout=120)
    assert r.stdout.count("\n") == 1 and r.stderr == "", r.stderr


def test_host_env_help_says_it_is_optional():
    r = _cli("host-env", "--help")
    assert "No host needs them" in " ".join(r.stdout.split())


@pytest.mark.slow
def test_export_ssp_then_simulate_it(tmp_path, fmu_dir):
    ssp_file = tmp_path / "bump_nominal.ssp"
    r = _cli("export-ssp", "bump", "--mode", "nominal", "--out", str(ssp_file), "--fmus",
             str(fmu_dir))
    assert r.returncode == 0, r.stderr
    assert ssp_file.is_file()
    r = _cli("simulate", str(ssp_file), "--stop", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    res = read_csv(ssp_file.with_suffix(".csv"))
    assert res.complete and res.names[0] == "time" and "estimator.alpha_hat" in res.names
    assert len(res.data) == 2001


def test_simulate_missing_file_is_one_clear_line(tmp_path):
    r = _cli("simulate", str(tmp_path / "nope.ssp"))
    assert r.returncode != 0
    assert len(r.stderr.strip().splitlines()) == 1 and "nope.ssp" in r.stderr


def test_host_env_names_the_python_library():
    r = _cli("host-env")
    assert r.returncode == 0
    assert "LD_PRELOAD=" in r.stdout and "libpython" in r.stdout and "PYTHONHOME=" in r.stdout


def test_host_env_puts_only_package_folders_on_pythonpath():
    """The console script's folder (.venv/bin) is no package location."""
    exe = Path(sys.executable).parent / "semiactive-ftc"
    r = subprocess.run([str(exe), "host-env"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    line = next(x for x in r.stdout.splitlines() if x.startswith("export PYTHONPATH="))
    entries = line.split("=", 1)[1].strip("'").split(":")
    assert "site-packages" in line
    assert str(exe.parent) not in entries, entries


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_keeps_partial_results(tmp_path, fmu_dir):
    """SIGINT mid-run: exit 130, every FMU freed, the CSV so far written beside the
    results folder (OUT.incomplete), marked incomplete."""
    import signal

    out = tmp_path / "rough"
    p = subprocess.Popen([sys.executable, "-m", "master", "run", "rough", "--out", str(out),
                          "--fmus", str(fmu_dir), "--quiet"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    wait_cpu(p, 4.0)  # well into the 600 s run (start-up takes ~1.7 s of CPU)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "interrupted by the user (Ctrl-C) at t = " in err
    assert not out.exists()  # no complete set was there: nothing in its place
    res = read_csv(tmp_path / "rough.incomplete" / "ftc_rough.csv")
    assert not res.complete and "interrupted" in res.metadata["error"]
    assert 0 < len(res.data) < 60001 and res["time"][-1] > 0.5
    assert [p.name for p in tmp_path.glob(".*")] == [".rough.lock"]  # no staging left


@pytest.mark.slow
def test_ctrl_c_in_the_adaptive_master_is_clean_too(tmp_path, fmu_dir):
    import signal

    out = tmp_path / "rough"
    p = subprocess.Popen([sys.executable, "-m", "master", "run", "rough", "--out", str(out),
                          "--fmus", str(fmu_dir), "--quiet", "--algorithm", "adaptive",
                          "--rtol", "1e-3", "--atol", "1e-6"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_cpu(p, 4.0)  # ~2 s simulated (the adaptive master costs ~1 s of CPU per second)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "interrupted by the user (Ctrl-C) at t = " in err and "Traceback" not in err
    res = read_csv(tmp_path / "rough.incomplete" / "ftc_rough.csv")
    assert not res.complete and res["time"][-1] > 0.5
