"""Several sweeps into one folder: the table is the union of what was run, every row
labelled as it ran, the summary compares only the runs of the spec being run, and nothing
is written through a symlink planted in the folder."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.sweep.test_spec import TWO_CONFIGS
from tests.sweep.test_sweep import _cli

pytestmark = pytest.mark.slow

def _sweep(spec: Path, out: Path, fmu_dir: Path, *args: str):
    r = _cli("sweep", str(spec), "--out", str(out), "--workers", "1", "--fmus", str(fmu_dir),
             "--quiet", *args)
    assert r.returncode == 0, r.stderr
    return r


def _rows(out: Path) -> list[dict]:
    return pq.read_table(out / "runs.parquet").to_pylist()


def _labelled_as_run(rows: list[dict]) -> None:
    for r in rows:
        params = json.loads(r["params"])
        if r.get("speed") is not None:
            assert params["road.speed"] == r["speed"], r
        if r.get("kmh") is not None:
            assert params["road.speed"] == r["kmh"], r


def test_a_subset_and_a_passive_only_spec_add_to_the_full_table(tmp_path, fmu_dir):
    full = tmp_path / "full.toml"
    full.write_text(TWO_CONFIGS)
    out = tmp_path / "out"
    _sweep(full, out, fmu_dir)
    first = _rows(out)
    assert len(first) == 8 and all(r["status"] == "ok" for r in first)
    r = _sweep(full, out, fmu_dir, "--only", "config=paper")  # the README's envelope workflow
    assert "4 runs: 0 run now, 4 reused" in r.stdout and "dropped" not in r.stderr
    assert sorted(r["key"] for r in _rows(out)) == sorted(r["key"] for r in first)
    passive = tmp_path / "passive.toml"
    passive.write_text(TWO_CONFIGS.replace('["ftc", "passive-c0"]', '["passive-c0"]')
                       .replace('values = ["paper", "realistic"]', 'values = ["paper"]'))
    r = _sweep(passive, out, fmu_dir)
    assert "2 runs: 0 run now, 2 reused" in r.stdout and "dropped" not in r.stderr
    rows = _rows(out)
    assert len(rows) == 8 + 2  # the passive spec's rows beside the full spec's
    assert {r["key"] for r in rows} == {r["key"] for r in first}
    assert len({r["spec"] for r in rows}) == 2
    _labelled_as_run(rows)
    assert "2 runs of this spec in the table" in (out / "summary.md").read_text()


def test_the_summary_of_an_edited_spec_never_pairs_it_with_the_old_one(tmp_path, fmu_dir):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nstop = 0.3\nmodes = ["ftc"]\n[axes.speed]\nset = "road.speed"\n'
                    'values = [30]\n')
    out = tmp_path / "out"
    _sweep(spec, out, fmu_dir)
    spec.write_text('[sweep]\nstop = 0.3\nmodes = ["nominal"]\n[axes.speed]\nset = '
                    '"road.speed"\nvalues = [90]\n')
    _sweep(spec, out, fmu_dir)
    rows = _rows(out)
    assert sorted((r["mode"], r["speed"]) for r in rows) == [("ftc", 30), ("nominal", 90)]
    _labelled_as_run(rows)
    summary = (out / "summary.md").read_text()
    assert "ftc vs nominal" not in summary and "no comparable runs" in summary


def test_nothing_is_written_through_a_planted_symlink(tmp_path, fmu_dir):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nstop = 0.3\nmodes = ["ftc", "nominal"]\n[axes.speed]\nset = '
                    '"road.speed"\nvalues = [30, 60]\n[axes.fault.levels]\n'
                    '"0.5" = { "fault.alpha0" = 0.5 }\n')
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim"
    (victim / "dir").mkdir(parents=True)
    (victim / "file").write_text("precious")
    before = {p.name: p.read_bytes() for p in victim.rglob("*") if p.is_file()}
    for name in ("summary.png", ".sweep.lock", "summary.md", "runs.parquet"):
        (out / name).symlink_to(victim / "file")
    for name in ("figures", "traces"):
        (out / name).symlink_to(victim / "dir", target_is_directory=True)
    _sweep(spec, out, fmu_dir, "--traces")
    assert {p.name: p.read_bytes() for p in victim.rglob("*") if p.is_file()} == before
    assert list((victim / "dir").iterdir()) == []
    for name in ("summary.png", "summary.md", "runs.parquet", "figures", "traces"):
        assert (out / name).exists() and not (out / name).is_symlink(), name
    assert not (out / ".sweep.lock").is_symlink()
    assert list((out / "figures").glob("*.png")) and len(list((out / "traces").glob("*.csv"))) == 4
