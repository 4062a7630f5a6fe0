"""Hostile input (issue 15): no silent wrong result, no lost or clobbered file, no archive
reaching outside itself. Each test reproduces one attack and asserts the clear message,
the kept file or the failing check."""

from __future__ import annotations

import fcntl
import io
import json
import os
import re
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmus.errors import MasterError
from master.engine.cosim import simulate
from master.engine.results import read_csv
from master.interop import ssp
from master.scenarios import passive_system
from tests.processes import wait_cpu

QUIET = {"sink": lambda *a: None}


@pytest.fixture(scope="module")
def good(tmp_path_factory, fmu_dir) -> Path:
    return ssp.export("passive_c0", "ftc", tmp_path_factory.mktemp("hostile") / "p.ssp", fmu_dir)


def _rewrite(src: Path, out: Path, edit_ssd=None, members: dict | None = None,
             drop: tuple[str, ...] = ()) -> Path:
    """A copy of the archive ``src`` with its SSD text edited, members replaced or added
    (name -> bytes or a function of the old bytes) and members dropped."""
    members = dict(members or {})
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            if info.filename in drop:
                continue
            data = zin.read(info.filename)
            if info.filename == ssp.SSD_NAME and edit_ssd is not None:
                data = edit_ssd(data.decode()).encode()
            new = members.pop(info.filename, None)
            if new is not None:
                data = new(data) if callable(new) else new
            zout.writestr(info, data)
        for name, data in members.items():
            zout.writestr(name, data, compress_type=zipfile.ZIP_DEFLATED)
    return out


def _cli(*args: str, env: dict | None = None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "master", *args], capture_output=True,
                          text=True, timeout=600, env=env, **kw)


def _one_line(r) -> str:
    lines = [ln for ln in r.stderr.strip().splitlines() if not ln.startswith("[")]
    assert r.returncode != 0 and len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    return lines[0]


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
def test_algebraic_loop_is_refused_naming_the_cycle(good, tmp_path, edit, cycle):
    bad = _rewrite(good, tmp_path / "loop.ssp", lambda s: s.replace(*edit))
    line = _one_line(_cli("simulate", str(bad), "--quiet"))
    assert "algebraic loop" in line and cycle in line and "--iterate-loops" in line
    assert not (tmp_path / "loop.csv").exists()


def test_algebraic_loop_iterated_on_request_agrees_with_its_sources(good, tmp_path):
    """A contracting loop (F_req = 1e-3 F_sa), iterated at every communication point:
    every recorded connected input equals its source output at the same time."""
    bad = _rewrite(good, tmp_path / "loop.ssp", lambda s: s.replace(*LOOP).replace(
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
def test_start_values_are_typed_and_range_checked(good, tmp_path, old, new, text):
    bad = _rewrite(good, tmp_path / "v.ssp", lambda s: s.replace(old, new, 1))
    line = _one_line(_cli("simulate", str(bad), "--quiet"))
    assert text in line, line


# -- outputs that would overwrite an input or each other -------------------------------------

def test_simulate_output_clashes_are_refused_before_the_run(good, tmp_path):
    r = _cli("simulate", str(good), "--out", str(tmp_path / "r.json"), "--quiet")
    assert "the result is a CSV" in _one_line(r)
    r = _cli("simulate", str(good), "--out", str(good), "--quiet")
    assert "the result is a CSV" in _one_line(r) and zipfile.is_zipfile(good)
    # an SSD named *.json: its default output's metadata would replace it
    with zipfile.ZipFile(good) as z:
        z.extractall(tmp_path / "unpacked")
    ssd = tmp_path / "unpacked" / "sys.json"
    os.replace(tmp_path / "unpacked" / ssp.SSD_NAME, ssd)
    before = ssd.read_bytes()
    line = _one_line(_cli("simulate", str(ssd), "--quiet"))
    assert "would overwrite the input" in line and ssd.read_bytes() == before


def test_unwritable_out_fails_before_the_first_run(fmu_dir, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = _cli("run", "passive", "--out", str(blocker / "sub"), "--fmus", str(fmu_dir))
    assert "cannot write results into" in _one_line(r)
    assert "running" not in r.stderr  # refused before any run was computed


# -- result sets: committed whole, never through a symlink, never replaced by a partial ----

def _metrics_bytes(folder: Path) -> bytes:
    return (folder / "metrics.json").read_bytes()


def test_a_planted_symlink_is_never_written_through(fmu_dir, tmp_path):
    out = tmp_path / "p"
    assert _cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "2",
                "--quiet").returncode == 0
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    for name in ("passive.png", "metrics.json", "passive_cmin.csv"):
        (out / name).unlink()
        (out / name).symlink_to(victim)
    r = _cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "2",
             "--quiet")
    assert r.returncode == 0, r.stderr
    assert victim.read_text() == "precious"
    assert not any(p.is_symlink() for p in out.iterdir())
    assert json.loads(_metrics_bytes(out))["runs"]["passive_cmin"]["peak_zs"] > 0


def test_files_are_created_with_the_usual_mode(fmu_dir, tmp_path):
    out = tmp_path / "p"
    assert _cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "1",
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


def test_an_interrupted_run_never_replaces_a_complete_one(fmu_dir, tmp_path):
    out = tmp_path / "set"
    assert _cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "1",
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
        r = _cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--quiet")
    assert "is being written by another run" in _one_line(r)
    assert not out.exists()


def test_a_killed_run_leaves_the_set_consistent_and_is_cleaned_up(fmu_dir, tmp_path):
    out = tmp_path / "set"
    assert _cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "1",
                "--quiet").returncode == 0
    before = _metrics_bytes(out)
    p = _start_rough(fmu_dir, out)
    _wait_running(p)
    p.kill()  # SIGKILL: no handler runs
    p.communicate(timeout=60)
    assert _metrics_bytes(out) == before
    assert list(tmp_path.glob(".set.staging-*"))  # what the killed run left
    assert _cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "1",
                "--quiet").returncode == 0
    assert not list(tmp_path.glob(".set.staging-*"))  # removed by the next run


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


def test_simulate_exits_130_on_ctrl_c_and_keeps_the_partial_csv_beside(good, tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "r.csv"
    p = subprocess.Popen([sys.executable, "-m", "master", "simulate", str(good), "--stop",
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


# -- untrusted archives ---------------------------------------------------------------------

def test_fmu_source_outside_the_archive_is_refused(good, tmp_path):
    outside = tmp_path / "QuarterCar.fmu"
    with zipfile.ZipFile(good) as z:
        outside.write_bytes(z.read("resources/QuarterCar.fmu"))
    for source in ("../QuarterCar.fmu", str(outside)):
        bad = _rewrite(good, tmp_path / "o.ssp", lambda s, src=source: s.replace(
            'source="resources/QuarterCar.fmu"', f'source="{src}"'))
        line = _one_line(_cli("simulate", str(bad), "--quiet"))
        assert "component 'plant': source" in line and ("outside" in line or "inside" in line)


def test_parameter_file_outside_the_archive_is_refused(tmp_path, fmu_dir):
    arch = ssp.export("passive_c0", "ftc", tmp_path / "s.ssp", fmu_dir, bindings="ssv")
    with zipfile.ZipFile(arch) as z:
        ssv = next(n for n in z.namelist() if n.endswith(".ssv"))
    bad = _rewrite(arch, tmp_path / "o.ssp", lambda s: s.replace(f'source="{ssv}"',
                                                                 'source="../../evil.ssv"'))
    assert "points outside the system's folder" in _one_line(_cli("simulate", str(bad),
                                                                  "--quiet"))


def test_malformed_parameter_file_is_one_line(tmp_path, fmu_dir):
    arch = ssp.export("passive_c0", "ftc", tmp_path / "s.ssp", fmu_dir, bindings="ssv")
    with zipfile.ZipFile(arch) as z:
        ssv = next(n for n in z.namelist() if n.endswith(".ssv"))
    bad = _rewrite(arch, tmp_path / "m.ssp", members={ssv: b"<ssv:ParameterSet"})
    assert "not valid XML" in _one_line(_cli("simulate", str(bad), "--quiet"))


def _edit_fmu_md(fmu: bytes, edit) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(fmu)) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zout.writestr(info, data)
    return out.getvalue()


def test_model_identifier_pointing_outside_the_fmu_is_refused(good, tmp_path):
    evil = lambda fmu: _edit_fmu_md(fmu, lambda s: re.sub(  # noqa: E731
        r'modelIdentifier="RoadProfile"', 'modelIdentifier="../../../tmp/evil"', s))
    bad = _rewrite(good, tmp_path / "m.ssp", members={"resources/RoadProfile.fmu": evil})
    line = _one_line(_cli("simulate", str(bad), "--quiet"))
    assert "modelIdentifier '../../../tmp/evil' is not a C identifier" in line


def test_zip_bomb_and_entry_flood_are_refused_before_unpacking(good, tmp_path):
    bomb = _rewrite(good, tmp_path / "b.ssp", members={"resources/zeros.bin": bytes(3 * 2**20)})
    assert bomb.stat().st_size < good.stat().st_size + 2**16  # 3 MiB compress to little
    line = _one_line(_cli("simulate", str(bomb), "--quiet", "--max-archive-mb", "2"))
    assert "unpacks to" in line and "--max-archive-mb" in line
    line = _one_line(_cli("simulate", str(good), "--quiet", "--max-archive-entries", "3"))
    assert "entries, more than the limit of 3" in line


def test_an_entry_outside_the_archive_is_refused(good, tmp_path):
    bad = _rewrite(good, tmp_path / "z.ssp", members={"../escaped.txt": b"x"})
    assert "points outside the archive" in _one_line(_cli("simulate", str(bad), "--quiet"))
    assert not (tmp_path / "escaped.txt").exists()


# -- memory bounded by the output, not by the run length ------------------------------------

def test_recorder_allocates_nothing_for_the_whole_run_up_front(fmu_dir):
    """--stop 1e9 used to allocate a table for 1e12 steps up front (MemoryError); now the
    recorder grows by chunks: interrupt after 50 ms and look at what was kept."""
    system = passive_system(fmu_dir, 1.0)

    def stop_soon(t, _stop):
        if t > 0.05:
            raise KeyboardInterrupt

    with pytest.raises(MasterError, match="interrupted") as e:
        simulate(system, 1e9, 1e-3, progress=stop_soon, **QUIET)
    part = e.value.result
    assert 50 <= len(part.data) <= 52 and part.metadata["rows"] == len(part.data)


def test_simulate_streams_the_csv_with_an_output_interval(good, tmp_path):
    out = tmp_path / "s.csv"
    r = _cli("simulate", str(good), "--stop", "30", "--output-interval", "0.01", "--out",
             str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    res = read_csv(out)
    assert res.complete and len(res.data) == 3001 and res.metadata["rows"] == 3001
    assert res["time"][-1] == pytest.approx(30.0)
