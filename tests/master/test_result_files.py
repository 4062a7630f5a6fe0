"""Result files: committed whole, never through a symlink, never replaced by a partial run;
a second writer refused; Ctrl-C and SIGTERM stop cleanly and keep what was written."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from master.engine.results import read_csv
from tests.processes import wait_cpu
from tests.ssp_archives import cli, one_line


def test_unwritable_out_fails_before_the_first_run(fmu_dir, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = cli("run", "passive", "--out", str(blocker / "sub"), "--fmus", str(fmu_dir))
    assert "cannot write results into" in one_line(r)
    assert "running" not in r.stderr  # refused before any run was computed


# -- result sets: committed whole, never through a symlink, never replaced by a partial ----

def _metrics_bytes(folder: Path) -> bytes:
    return (folder / "metrics.json").read_bytes()


@pytest.mark.slow
def test_a_planted_symlink_is_never_written_through(fmu_dir, tmp_path):
    out = tmp_path / "p"
    assert cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "2",
                "--quiet").returncode == 0
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    for name in ("passive.png", "metrics.json", "passive_cmin.csv"):
        (out / name).unlink()
        (out / name).symlink_to(victim)
    r = cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "2",
             "--quiet")
    assert r.returncode == 0, r.stderr
    assert victim.read_text() == "precious"
    assert not any(p.is_symlink() for p in out.iterdir())
    assert json.loads(_metrics_bytes(out))["runs"]["passive_cmin"]["peak_zs"] > 0


@pytest.mark.slow
def test_files_are_created_with_the_usual_mode(fmu_dir, tmp_path):
    out = tmp_path / "p"
    assert cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "1",
                "--quiet").returncode == 0
    umask = os.umask(0)
    os.umask(umask)
    for p in out.iterdir():
        assert p.stat().st_mode & 0o777 == 0o666 & ~umask, p
    assert out.stat().st_mode & 0o777 == 0o777 & ~umask


def _start_rough(fmu_dir, out: Path, env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "master", "run", "rough", "--out", str(out),
                             "--fmus", str(fmu_dir), "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _wait_running(p: subprocess.Popen, cpu: float = 4.0) -> None:
    """Until ``p`` is stepping: start-up (imports, FMUs unpacked and instantiated) takes
    ~1.7 s of CPU, the rough run ~0.07 s of CPU per simulated second."""
    wait_cpu(p, cpu)


@pytest.mark.slow
def test_an_interrupted_run_never_replaces_a_complete_one(fmu_dir, tmp_path):
    out = tmp_path / "set"
    assert cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "1",
                "--quiet").returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    p = _start_rough(fmu_dir, out)
    _wait_running(p)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert {q.name: q.read_bytes() for q in out.iterdir()} == before  # untouched, consistent
    part = read_csv(tmp_path / "set.incomplete" / "ftc_rough.csv")
    assert not part.complete and "interrupted" in part.metadata["error"]
    assert "set.incomplete" in err and "is unchanged" in err


def test_a_second_writer_is_refused_while_one_runs(fmu_dir, tmp_path):
    out = tmp_path / "set"
    with open(tmp_path / ".set.lock", "a+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another run holds the set
        r = cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--quiet")
    assert "is being written by another run" in one_line(r)
    assert not out.exists()


@pytest.mark.slow
def test_a_killed_run_leaves_the_set_consistent_and_is_cleaned_up(fmu_dir, tmp_path):
    out = tmp_path / "set"
    assert cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "1",
                "--quiet").returncode == 0
    before = _metrics_bytes(out)
    p = _start_rough(fmu_dir, out)
    _wait_running(p)
    p.kill()  # SIGKILL: no handler runs
    p.communicate(timeout=60)
    assert _metrics_bytes(out) == before
    assert list(tmp_path.glob(".set.staging-*"))  # what the killed run left
    assert cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "1",
                "--quiet").returncode == 0
    assert not list(tmp_path.glob(".set.staging-*"))  # removed by the next run


@pytest.mark.slow
def test_sigterm_is_taken_like_ctrl_c_and_cleans_its_temporary_files(fmu_dir, tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "set"
    p = _start_rough(fmu_dir, out, env=dict(os.environ, TMPDIR=str(tmp)))
    _wait_running(p)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 143, err
    assert "terminated (SIGTERM) at t = " in err and "Traceback" not in err
    assert not read_csv(tmp_path / "set.incomplete" / "ftc_rough.csv").complete
    assert list(tmp.iterdir()) == []  # extracted FMUs removed


@pytest.mark.slow
def test_simulate_exits_130_on_ctrl_c_and_keeps_the_partial_csv_beside(passive_ssp, tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "r.csv"
    p = subprocess.Popen([sys.executable, "-m", "master", "simulate", str(passive_ssp), "--stop",
                          "600", "--out", str(out), "--quiet"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=dict(os.environ, TMPDIR=str(tmp)))
    _wait_running(p, 4.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert not out.exists()
    part = read_csv(tmp_path / "r.incomplete.csv")
    assert not part.complete and part["time"][-1] > 0.1
    assert list(tmp.iterdir()) == []  # the unpacked archive and extracted FMUs removed


def test_ctrl_c_outside_any_run_is_one_line(monkeypatch, capsys):
    from master.app import cli
    from master.app.commands import host_env

    def boom(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(host_env, "run", boom)
    assert cli.main(["host-env"]) == 130
    assert capsys.readouterr().err == "semiactive-ftc: interrupted (Ctrl-C)\n"
