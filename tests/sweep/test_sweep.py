"""``semiactive-ftc sweep`` as a user runs it: on local Dask workers, and on a cluster of
a `dask scheduler` and two `dask worker` processes on 127.0.0.1 with one worker killed
mid-sweep; the same table everywhere."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.paths import ROOT

SMOKE = ROOT / "sweeps" / "smoke.toml"


def _cli(*args, timeout=900):
    return subprocess.run([sys.executable, "-m", "master", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def content(path: Path):
    """The table without the wall times (the only column that differs between runs)."""
    return pq.read_table(path).drop(["wall_time"])


@pytest.fixture(scope="session")
def smoke_one_worker(tmp_path_factory, fmu_dir) -> Path:
    out = tmp_path_factory.mktemp("smoke1")
    r = _cli("sweep", str(SMOKE), "--out", str(out), "--workers", "1", "--fmus", str(fmu_dir))
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.slow
def test_smoke_table_summary_and_figures(smoke_one_worker):
    out = smoke_one_worker
    t = pq.read_table(out / "runs.parquet")
    rows = t.to_pylist()
    assert len(rows) == 8 * 5 and all(r["status"] == "ok" for r in rows)
    assert [(r["point"], r["mode"]) for r in rows[:5]] == [
        (0, m) for m in ("ftc", "nominal", "oracle-ftc", "passive-c0", "passive-cmin")]
    for col in ("road", "speed", "fault", "config", "mode", "params", "peak_zs", "rms_zs_ddot",
                "alpha_hat_settle_time", "alpha_hat_mae", "alpha_hat_detect_time",
                "alpha_hat_false_alarm", "wall_time", "status", "key", "fmu_digest"):
        assert col in t.column_names, col
    ftc = [r for r in rows if r["mode"] == "ftc"]
    assert all(r["alpha_hat_mae"] is not None for r in ftc)
    assert all(r["alpha_hat_mae"] is None for r in rows if r["mode"].startswith("passive"))
    faulty = [r for r in ftc if r["fault"] == "0.5"]
    assert all(r["alpha_hat_false_alarm"] is None for r in faulty)
    assert all(r["alpha_hat_detect_time"] is not None for r in faulty)
    # oracle-ftc is fed the true alpha: with a 50 % leak it differs from ftc
    by = {(r["point"], r["mode"]): r for r in rows}
    p = faulty[0]["point"]
    assert by[p, "oracle-ftc"]["rms_zs_ddot"] != by[p, "ftc"]["rms_zs_ddot"]
    assert not (out / "traces").exists() and not list(out.glob("*.csv"))
    for r in rows:  # the environment that computed each row
        env = json.loads(r["environment"])
        assert env["packages"]["numpy"] and env["python"] and "locked" in env
    summary = (out / "summary.md").read_text()
    assert "## Headline" in summary and "ftc vs nominal" in summary
    for road in ("bump 3 cm", "ISO C"):
        assert f"## config paper, road {road}" in summary
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figures == ["heatmap_paper_ISO_C.png", "heatmap_paper_bump_3_cm.png"]
    assert (out / "summary.png").is_file()


@pytest.mark.slow
def test_row_equals_run_with_the_same_set(smoke_one_worker, tmp_path, fmu_dir):
    """The sweep's row of a point has exactly the metrics of `run bump --set` of it."""
    rows = pq.read_table(smoke_one_worker / "runs.parquet").to_pylist()
    point = next(r["point"] for r in rows if r["road"] == "bump 3 cm" and r["speed"] == 60
                 and r["fault"] == "0.5")
    mine = {r["mode"]: r for r in rows if r["point"] == point}
    params = json.loads(mine["ftc"]["params"])
    sets = [a for k, v in params.items()
            for a in ("--set", f"{k}={str(v).lower() if isinstance(v, bool) else v}")]
    r = _cli("run", "bump", "--out", str(tmp_path), "--fmus", str(fmu_dir), "--quiet",
             "--stop", str(mine["ftc"]["stop"]), *sets)
    assert r.returncode == 0, r.stderr
    ran = json.loads((tmp_path / "metrics.json").read_text())["runs"]
    for mode, name in (("ftc", "ftc"), ("nominal", "nominal"), ("passive-c0", "passive_c0")):
        assert ran[name], name
        for key, value in ran[name].items():
            assert mine[mode][key] == value, (mode, key)


@pytest.mark.slow
def test_two_workers_give_the_same_table(smoke_one_worker, tmp_path, fmu_dir):
    r = _cli("sweep", str(SMOKE), "--out", str(tmp_path), "--workers", "2", "--fmus",
             str(fmu_dir))
    assert r.returncode == 0, r.stderr
    assert "(2 workers)" in r.stderr
    assert content(tmp_path / "runs.parquet").equals(
        content(smoke_one_worker / "runs.parquet"))


@pytest.mark.slow
def test_rerun_skips_the_runs_done(smoke_one_worker, tmp_path, fmu_dir):
    import shutil

    out = tmp_path / "again"
    shutil.copytree(smoke_one_worker, out)
    before = content(out / "runs.parquet")
    r = _cli("sweep", str(SMOKE), "--out", str(out), "--fmus", str(fmu_dir))
    assert r.returncode == 0, r.stderr
    assert "40 runs: 0 run now, 40 reused, 0 failed" in r.stdout
    assert "local cluster" not in r.stderr  # nothing to run: no cluster started
    assert content(out / "runs.parquet").equals(before)


BAD = """
[sweep]
stop = 1.0
modes = ["ftc", "passive-cmin"]
[axes.fault.levels]
"0.5" = { "fault.alpha0" = 0.5 }
# within the declared ranges, refused by the FaultProfile FMU: the ramp ends before it starts
"bad ramp" = { "fault.shape" = 3, "fault.t0" = 0.5, "fault.t1" = 0.2 }
"0.7" = { "fault.alpha0" = 0.7 }
"""


@pytest.mark.slow
def test_a_failing_run_is_a_row_not_the_end(tmp_path, fmu_dir):
    spec = tmp_path / "bad.toml"
    spec.write_text(BAD)
    out = tmp_path / "out"
    r = _cli("sweep", str(spec), "--out", str(out), "--workers", "2", "--fmus", str(fmu_dir))
    assert r.returncode == 1
    assert r.stderr.strip().splitlines()[-1].startswith("semiactive-ftc: 2 of 6 runs failed")
    rows = pq.read_table(out / "runs.parquet").to_pylist()
    assert len(rows) == 6
    status = {(r["fault"], r["mode"]): r["status"] for r in rows}
    for mode in ("ftc", "passive-cmin"):
        assert status["0.5", mode] == status["0.7", mode] == "ok"
        err = status["bad ramp", mode]
        assert "t1 = 0.2 is not allowed" in err and "\n" not in err
    bad = [r for r in rows if r["fault"] == "bad ramp"]
    assert all(r["peak_zs"] is None for r in bad)
    assert "## Failed runs" in (out / "summary.md").read_text()
    # a rerun keeps the runs that succeeded and tries the failed ones again
    r = _cli("sweep", str(spec), "--out", str(out), "--workers", "1", "--fmus", str(fmu_dir))
    assert r.returncode == 1
    assert "6 runs: 2 run now, 4 reused, 2 failed" in r.stdout


@pytest.mark.slow
def test_a_second_sweep_into_the_same_folder_is_refused(tmp_path, fmu_dir):
    """Two sweeps into one folder would each rewrite the table from their own view."""
    import fcntl

    spec = tmp_path / "one.toml"
    spec.write_text('[sweep]\nstop = 0.1\nmodes = ["passive-c0"]\n')
    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".sweep.lock", "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running sweep holds it
        r = _cli("sweep", str(spec), "--out", str(out), "--workers", "1", "--fmus",
                 str(fmu_dir), "--quiet")
    assert r.returncode == 1, r.stderr
    assert "another sweep is writing into this folder" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (out / "runs.parquet").exists()
    r = _cli("sweep", str(spec), "--out", str(out), "--workers", "1", "--fmus", str(fmu_dir),
             "--quiet")
    assert r.returncode == 0, r.stderr  # released: the next sweep runs
    assert (out / "runs.parquet").is_file()


@pytest.mark.slow
def test_traces_only_when_asked(tmp_path, fmu_dir):
    spec = tmp_path / "one.toml"
    spec.write_text('[sweep]\nstop = 0.5\nmodes = ["passive-c0"]\n')
    r = _cli("sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1",
             "--traces", "--fmus", str(fmu_dir))
    assert r.returncode == 0, r.stderr
    row = pq.read_table(tmp_path / "out" / "runs.parquet").to_pylist()[0]
    csv = tmp_path / "out" / "traces" / f"{row['key']}.csv"
    assert csv.is_file() and csv.read_text().startswith("time,")


DASK = Path(sys.executable).parent / "dask"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(procs: list[subprocess.Popen]) -> None:
    """SIGTERM to each process group (nanny and its worker), SIGKILL what is left."""
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + 30
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    for p in procs:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait(timeout=10)


@pytest.fixture
def cluster(tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = []

    def start(*args: str, log: str) -> subprocess.Popen:
        fh = open(tmp_path / log, "w")
        logs.append(fh)
        return subprocess.Popen([str(DASK), *args], stdout=fh, stderr=subprocess.STDOUT,
                                start_new_session=True, cwd=tmp_path)

    procs = [start("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
                   log="scheduler.log")]
    try:
        for i in (1, 2):
            # each worker has its own local directory and never sees the client's FMU folder
            procs.append(start("worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                               "--no-dashboard", "--local-directory", str(tmp_path / f"w{i}"),
                               log=f"worker{i}.log"))
        from distributed import Client

        client = Client(address, timeout="60s")
        client.wait_for_workers(2, timeout=120)
        yield address, client
        client.close()
    finally:
        _stop(procs)
        for fh in logs:
            fh.close()


@pytest.mark.slow
def test_smoke_on_a_cluster_with_a_worker_killed_mid_sweep(cluster, smoke_one_worker,
                                                           tmp_path, fmu_dir):
    address, client = cluster
    pids = client.run(os.getpid)  # worker address -> pid of the worker process
    out = tmp_path / "out"
    sweep = subprocess.Popen([sys.executable, "-m", "master", "sweep", str(SMOKE), "--out",
                              str(out), "--scheduler", address, "--fmus", str(fmu_dir)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             cwd=ROOT)
    try:
        victim, seen = None, set()
        deadline = time.monotonic() + 300
        while victim is None and time.monotonic() < deadline and sweep.poll() is None:
            running = {w: [k for k in keys if str(k).startswith("sftc-run-")]
                       for w, keys in client.processing().items()}
            seen.update(k for keys in running.values() for k in keys)
            busy = [w for w, keys in running.items() if keys]
            if busy and len(seen) >= 4:  # a few runs in (a run takes ~0.1 s now), one running
                victim = busy[0]
                os.kill(pids[victim], signal.SIGKILL)
            time.sleep(0.01)
        assert victim is not None, "the sweep ended before a worker could be killed"
        stdout, stderr = sweep.communicate(timeout=600)
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
    assert sweep.returncode == 0, stderr
    assert "on the cluster at " + address in stderr and "(2 workers)" in stderr
    assert "40 runs: 40 run now, 0 reused, 0 failed" in stdout
    # the nanny restarted the killed worker: a new process took its place
    assert pids[victim] not in client.run(os.getpid).values()
    assert content(out / "runs.parquet").equals(content(smoke_one_worker / "runs.parquet"))
