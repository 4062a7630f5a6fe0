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


# -- --out never deletes what the project did not write ------------------------------------

def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_run_out_refuses_a_folder_of_user_files(fmu_dir, tmp_path):
    out = tmp_path / "thesis"
    (out / "chapters").mkdir(parents=True)
    (out / "notes.txt").write_text("precious")
    (out / "chapters" / "one.tex").write_text("also precious")
    before = _tree(out)
    r = cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--quiet")
    line = one_line(r)
    assert str(out) in line and "not a result set" in line and "chapters" in line
    assert _tree(out) == before
    assert not list(tmp_path.glob(".thesis.staging-*"))


def test_run_out_refuses_the_folder_of_its_own_fmus(fmu_dir, tmp_path):
    fmus = tmp_path / "fmus"
    fmus.mkdir()
    for f in fmu_dir.glob("*.fmu"):
        (fmus / f.name).write_bytes(f.read_bytes())
    before = _tree(fmus)
    r = cli("run", "passive", "--fmus", str(fmus), "--out", str(fmus), "--quiet")
    assert "not a result set" in one_line(r)
    assert _tree(fmus) == before


def test_run_out_refuses_a_sweep_folder(tmp_path):
    from fmus.errors import OutputError
    from master.engine.results import ResultSet

    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / ".sweep.lock").write_text("")
    (sweep / "runs.parquet").write_bytes(b"PAR1")
    (sweep / "summary.md").write_text("# Sweep")
    before = _tree(sweep)
    try:
        ResultSet(sweep)
    except OutputError as e:
        assert "not a result set" in str(e)
    else:
        raise AssertionError("a sweep's folder was taken as a result set")
    assert _tree(sweep) == before


def test_a_result_set_with_a_sweep_table_added_is_not_replaced(tmp_path):
    from fmus.errors import OutputError
    from master.engine.results import ResultSet

    rs = ResultSet(tmp_path / "set")
    (rs.path("metrics.json")).write_text('{"runs": {}}')
    rs.commit()
    assert ResultSet(tmp_path / "set").abandon() is None  # a set of ours: taken
    (tmp_path / "set" / "runs.parquet").write_bytes(b"PAR1")
    try:
        ResultSet(tmp_path / "set")
    except OutputError as e:
        assert "runs.parquet" in str(e)
    else:
        raise AssertionError("a folder with a sweep table in it was taken as a result set")


def test_a_failed_run_keeps_a_user_folder_named_like_its_incomplete_set(tmp_path):
    from master.engine.results import ResultSet

    user = tmp_path / "set.incomplete"
    user.mkdir()
    (user / "mine.txt").write_text("precious")
    rs = ResultSet(tmp_path / "set")
    rs.path("a.csv").write_text("time\n0.0\n")
    where = rs.abandon()
    assert where == tmp_path / "set.incomplete-1" and (where / "a.csv").is_file()
    assert (user / "mine.txt").read_text() == "precious"
    rs = ResultSet(tmp_path / "set")  # an incomplete set of ours is replaced by the next
    rs.path("b.csv").write_text("time\n0.0\n")
    assert rs.abandon() == where and sorted(p.name for p in where.iterdir() if
                                            not p.name.startswith(".")) == ["b.csv"]


def test_an_existing_result_set_written_before_the_marker_is_replaced(fmu_dir, tmp_path):
    out = tmp_path / "old"
    out.mkdir()
    (out / "metrics.json").write_text('{"runs": {"passive_cmin": {}}}')
    (out / "passive_cmin.csv").write_text("time\n0.0\n")
    r = cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "1",
            "--quiet")
    assert r.returncode == 0, r.stderr
    assert read_csv(out / "passive_cmin.csv")["time"][-1] == 1.0  # the new run's
    assert (out / ".semiactive-ftc-results").is_file()
