"""Sweep specs, plans and the results table, without running anything (master/sweep)."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from master.sweep import plan as plan_mod
from master.sweep import shipping, table
from master.sweep.spec import SpecError, load, parse_only, points
from tests.paths import ROOT


def _spec(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


GRID = """
[sweep]
stop = 2.0
modes = ["ftc", "passive-c0"]
[set]
"road.bump_start" = 0.5
[axes.speed]
set = "road.speed"
range = [20, 40, 10]
[axes.seed]
set = "road.seed"
seeds = 2
[axes.road.levels]
"bump" = { "road.profile" = 1 }
"ISO B" = { "road.profile" = 2, "road.road_class" = 2, stop = 5.0 }
"""


def test_grid_ranges_seeds_levels_and_settings(tmp_path):
    spec = load(_spec(tmp_path, GRID))
    pts = points(spec)
    assert len(pts) == 3 * 2 * 2
    assert [p.labels["speed"] for p in pts[:4]] == [20, 20, 20, 20]
    p = pts[1]
    assert p.labels == {"speed": 20, "seed": 1, "road": "ISO B"}
    assert p.params == {"road.bump_start": 0.5, "road.speed": 20, "road.seed": 1,
                        "road.profile": 2, "road.road_class": 2}
    assert p.stop == 5.0 and pts[0].stop == 2.0 and p.config == "paper"
    assert p.modes == ("ftc", "passive-c0")


def test_blocks_take_subsets_and_drop_axes(tmp_path):
    spec = load(_spec(tmp_path, GRID + """
[[blocks]]
name = "bumps"
road = ["bump"]
seed = []
speed = [20, 90]
stop = 6.0
[[blocks]]
name = "rough"
road = ["ISO B"]
modes = ["ftc"]
"""))
    pts = points(spec)
    bumps = [p for p in pts if p.block == "bumps"]
    rough = [p for p in pts if p.block == "rough"]
    assert [p.labels["speed"] for p in bumps] == [20, 90]
    assert all(p.labels["seed"] is None and "road.seed" not in p.params for p in bumps)
    assert all(p.stop == 6.0 for p in bumps)
    assert len(rough) == 3 * 2 and all(p.modes == ("ftc",) and p.stop == 5.0 for p in rough)
    assert [p.index for p in pts] == list(range(len(pts)))


def test_random_sample_is_seeded_and_only_keeps_indices(tmp_path):
    text = GRID.replace("[sweep]", "[sweep]\nsample = { random = 5, seed = 3 }")
    a, b = points(load(_spec(tmp_path, text))), points(load(_spec(tmp_path, text)))
    assert len(a) == 5 and [p.params for p in a] == [p.params for p in b]
    other = points(load(_spec(tmp_path, text.replace("seed = 3", "seed = 4"))))
    assert [p.params for p in other] != [p.params for p in a]
    spec = load(_spec(tmp_path, GRID))
    sub = points(spec, parse_only(["road=ISO B", "speed=30,40"], spec))
    full = {p.index: p for p in points(spec)}
    assert len(sub) == 4
    for p in sub:
        assert p.labels["road"] == "ISO B" and p.labels["speed"] in (30, 40)
        assert full[p.index].params == p.params


@pytest.mark.parametrize("text, words", [
    ("[sweep]\nmode = ['ftc']", ["sweep", "unknown key(s) mode"]),
    ("[sweep]\nmodes = ['ftc', 'lqr']", ["mode 'lqr' is not known"]),
    ("[sweep]\nscenario = 'highway'", ["'highway' is not a base scenario"]),
    ("[axes.speed]\nvalues = [1]", ["axes.speed", "needs set = TARGET"]),
    ("[axes.speed]\nset = 'speed'\nvalues = [1]", ["neither INSTANCE.VARIABLE"]),
    ("[axes.speed]\nset = 'road.speed'\nvalues = [1]\nrange = [1, 2, 1]",
     ["exactly one of values, range, seeds"]),
    ("[axes.speed]\nset = 'road.speed'\nrange = [5, 1, 1]", ["to is below from"]),
    ("[axes.mode]\nset = 'road.speed'\nvalues = [1]", ["'mode' is a column"]),
    ("[axes.r.levels]\na = { 'road.profile' = 1 }\n[[blocks]]\nr = ['b']",
     ["'b' is not a level of axis r"]),
    ("[report]\nx = 'speed'", ["report.x", "'speed' is not an axis"]),
    ("[sweep\n", ["not valid TOML"]),
])
def test_spec_errors_are_one_line_naming_the_key(tmp_path, text, words):
    with pytest.raises(SpecError) as e:
        load(_spec(tmp_path, text))
    msg = str(e.value)
    assert len(msg.splitlines()) == 1 and "s.toml" in msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("extra, words", [
    ('"road.sped" = 1.0', ["point", "road.sped", "no parameter or input 'sped'"]),
    ('"road.bump_length" = "fast"', ["road.bump_length='fast': a string", "[1e-06, inf)"]),
    ('"road.bump_height" = true', ["not a Real"]),
    ('"road.road_class" = 1.5', ["not an Integer"]),
    ('"fault.alpha0" = 2.0', ["out of range", "[0, 1]"]),
    ('"sensorz.seed" = 1', ["no instance 'sensorz'"]),
])
def test_plan_refuses_bad_start_values_naming_the_point(tmp_path, fmu_dir, extra, words):
    spec = load(_spec(tmp_path, GRID.replace('"road.bump_start" = 0.5',
                                             f'"road.bump_start" = 0.5\n{extra}')))
    with pytest.raises(SpecError) as e:
        plan_mod.plan(spec, points(spec), fmu_dir)
    msg = str(e.value)
    assert len(msg.splitlines()) == 1
    for w in words:
        assert w in msg, msg


def test_config_that_bump_system_lacks_is_refused_up_front(tmp_path, fmu_dir):
    spec = load(_spec(tmp_path, GRID + '[axes.config]\nset = "config"\n'
                      'values = ["paper", "nonexistent"]\n'))
    with pytest.raises(SpecError, match="config 'nonexistent'"):
        plan_mod.plan(spec, points(spec), fmu_dir)
    only = points(spec, parse_only(["config=paper"], spec))
    tasks, _ = plan_mod.plan(spec, only, fmu_dir)
    assert {t.config for t in tasks} == {"paper"}


def test_keys_follow_what_determines_a_run(tmp_path, fmu_dir):
    spec = load(_spec(tmp_path, GRID))
    tasks, bundle = plan_mod.plan(spec, points(spec), fmu_dir)
    assert len(tasks) == 12 * 2
    ftc = [t for t in tasks if t.mode == "ftc"]
    assert len({t.key for t in ftc}) == len(ftc)
    # typed start values: TOML 20 and 20.0 for a Real are the same run
    spec2 = load(_spec(tmp_path, GRID.replace("range = [20, 40, 10]",
                                              "values = [20.0, 30.0, 40.0]")))
    tasks2, _ = plan_mod.plan(spec2, points(spec2), fmu_dir)
    assert [t.key for t in tasks] == [t.key for t in tasks2]
    assert all(t.digest == bundle.digest for t in tasks)
    # the start values of instances a mode does not have do not make two runs differ
    spec3 = load(_spec(tmp_path, GRID + '[axes.gamma]\nset = "estimator.gamma"\n'
                       'values = [1.0, 2.0]\n'))
    tasks3, _ = plan_mod.plan(spec3, points(spec3), fmu_dir)
    passive = [t for t in tasks3 if t.mode == "passive-c0"]
    assert len({t.key for t in passive}) == len(passive) // 2
    assert all("estimator.gamma" not in dict(t.params) for t in passive)


def test_table_content_does_not_depend_on_completion_order(tmp_path, fmu_dir):
    spec = load(_spec(tmp_path, GRID))
    pts = points(spec)
    tasks, _ = plan_mod.plan(spec, pts, fmu_dir)
    rng = random.Random(1)
    results = {t.key: {"metrics": {"peak_zs": rng.random(), "alpha_hat_mae": None
                                   if t.mode != "ftc" else rng.random()},
                       "wall_time": 1.0, "status": "ok"} for t in tasks}
    rows = [table.row(spec, pts[t.point], t, results[t.key]) for t in tasks]
    names = table.metric_names(list(results.values()))
    a = table.to_arrow(rows, spec, names)
    shuffled = rows[:]
    rng.shuffle(shuffled)
    b = table.to_arrow(shuffled, spec, names)
    assert a.equals(b)
    table.write(tmp_path / "t.parquet", shuffled, spec, names)
    back, back_names = table.read(tmp_path / "t.parquet")
    assert back_names == names and back == a.to_pylist()
    assert a.column_names[:5] == ["point", "block", "speed", "seed", "road"]


def test_fmus_reach_a_worker_as_bytes(tmp_path, fmu_dir):
    """The worker plugin writes the client's FMU bytes into the worker's own folder."""
    files = sorted(fmu_dir.glob("*.fmu"))
    bundle = shipping.FmuBundle.read(files)
    plugin = shipping.FmuShipping(bundle)

    class FakeWorker:
        local_directory = str(tmp_path / "worker")

    plugin.setup(FakeWorker())
    folder = shipping.fmu_folder(bundle.digest)
    assert folder.is_relative_to(tmp_path / "worker")
    for f in files:
        assert (folder / f.name).read_bytes() == f.read_bytes()
    mtimes = [(folder / f.name).stat().st_mtime_ns for f in files]
    plugin.setup(FakeWorker())  # the next sweep of the same FMUs: the same files, untouched
    assert [(folder / f.name).stat().st_mtime_ns for f in files] == mtimes
    with pytest.raises(Exception, match="not shipped to this worker"):
        shipping.fmu_folder("0" * 64)


def test_shipped_specs_load(fmu_dir):
    for name, only in (("smoke", ["config=paper"]), ("envelope", ["road=flat,pothole"])):
        spec = load(ROOT / "sweeps" / f"{name}.toml")
        tasks, _ = plan_mod.plan(spec, points(spec, parse_only(only, spec)), fmu_dir)
        assert tasks, name
    spec = load(ROOT / "sweeps" / "envelope.toml")
    pts = points(spec)
    roads = [p for p in pts if p.block == "roads"]
    per_speed = {v: {p.labels["seed"] for p in roads if p.labels["speed"] == v}
                 for v in {p.labels["speed"] for p in roads}}
    assert per_speed and all(len(s) >= 20 for s in per_speed.values()), per_speed
    assert all(p.stop == 20.0 for p in roads)
    flat = [p for p in pts if p.labels["road"] == "flat"]
    assert flat and all(p.modes == ("ftc",) and p.stop == 20.0 for p in flat)
    events = {p.labels["road"] for p in pts if p.block != "references, events"}
    assert {"pothole", "bump train", "bump 3 cm"} <= events
    assert any(p.labels["speed"] == 110 and p.labels["road"] == "bump 3 cm" for p in pts)


def test_rough_base_scenario_starts_from_its_road_and_fault(tmp_path, fmu_dir):
    spec = load(_spec(tmp_path, '[sweep]\nscenario = "rough"\nmodes = ["ftc"]\n'))
    (p,) = points(spec)
    assert p.stop == 600.0
    assert p.params["road.profile"] == 2 and p.params["road.road_class"] == 4
    assert p.params["fault.shape"] == 4 and p.params["fault.alpha1"] == 0.3
    tasks, _ = plan_mod.plan(spec, [p], fmu_dir)
    assert dict(tasks[0].params)["fault.period"] == 120.0


# -- a table never mixes specs, subsets or targets --------------------------------------------

TWO_CONFIGS = """
[sweep]
stop = 0.2
modes = ["ftc", "passive-c0"]
[axes.config]
set = "config"
values = ["paper", "realistic"]
[axes.speed]
set = "road.speed"
values = [30, 60]
"""


def test_a_run_has_the_same_key_in_a_subset_and_in_a_passive_only_spec(tmp_path, fmu_dir):
    """The key and fmu_digest of a run depend on the FMU files that run uses, not on
    those of the other runs planned with it."""
    spec = load(_spec(tmp_path, TWO_CONFIGS))
    full, _ = plan_mod.plan(spec, points(spec), fmu_dir)
    subset, _ = plan_mod.plan(spec, points(spec, parse_only(["config=paper"], spec)), fmu_dir)
    passive_only = load(_spec(tmp_path, TWO_CONFIGS.replace('["ftc", "passive-c0"]',
                                                            '["passive-c0"]')))
    alone, _ = plan_mod.plan(passive_only, points(passive_only), fmu_dir)
    by_key = {t.key: t for t in full}
    assert all(t.key in by_key and by_key[t.key].build == t.build for t in subset + alone)
    assert len({t.build for t in full if t.mode == "ftc"}) == 2  # realistic: + Sensors.fmu


@pytest.mark.parametrize("extra, words", [
    ('[axes.kmh]\nset = "road.speed"\nvalues = [90]\n', "axes.speed and axes.kmh"),
    ('[axes.fast.levels]\n"yes" = { "road.speed" = 90, "road.profile" = 1 }\n',
     "axes.speed and axes.fast"),
])
def test_two_axes_setting_one_target_are_refused(tmp_path, extra, words):
    with pytest.raises(SpecError) as e:
        load(_spec(tmp_path, TWO_CONFIGS + extra))
    msg = str(e.value)
    assert words in msg and "road.speed" in msg and "\n" not in msg


def test_two_axes_setting_one_target_in_different_blocks_are_fine(tmp_path):
    text = TWO_CONFIGS + ('[axes.kmh]\nset = "road.speed"\nvalues = [90]\n'
                          '[[blocks]]\nname = "a"\nkmh = []\n[[blocks]]\nname = "b"\nspeed = []\n')
    pts = points(load(_spec(tmp_path, text)))
    assert sorted({p.params["road.speed"] for p in pts}) == [30, 60, 90]
    for p in pts:  # every label says what ran
        label = p.labels["speed"] if p.labels["speed"] is not None else p.labels["kmh"]
        assert p.params["road.speed"] == label


def test_a_grid_too_large_is_refused_before_it_is_enumerated(tmp_path):
    axes = "".join(f'[axes.{name}]\nset = "road.{target}"\nrange = [1, 1000, 1]\n'
                   for name, target in (("a", "seed"), ("b", "speed"), ("c", "bump_start")))
    text = '[sweep]\nmodes = ["ftc"]\nsample = { random = 5, seed = 1 }\n' + axes
    with pytest.raises(SpecError) as e:  # it took a MemoryError traceback
        load(_spec(tmp_path, text))
    assert "make 1e+09 points: at most 1000000" in str(e.value)


def test_an_axis_named_like_a_metric_is_refused(tmp_path):
    with pytest.raises(SpecError) as e:
        load(_spec(tmp_path, '[sweep]\nmodes = ["ftc"]\n[axes.peak_zs]\nset = "road.speed"\n'
                   'values = [30]\n'))
    assert "axes.peak_zs" in str(e.value) and "(a metric)" in str(e.value)


def test_an_axis_that_changed_type_keeps_every_row(tmp_path, fmu_dir):
    """Rows of a spec with values 30, 60 and of one with levels "slow", "fast" in one
    table: every label kept (as text), none lost after the runs."""
    a = load(_spec(tmp_path, '[sweep]\nstop = 0.2\nmodes = ["passive-c0"]\n[axes.speed]\n'
                   'set = "road.speed"\nvalues = [30, 60]\n'))
    b = load(_spec(tmp_path, '[sweep]\nstop = 0.2\nmodes = ["passive-c0"]\n'
                   '[axes.speed.levels]\n"slow" = { "road.speed" = 20 }\n'
                   '"fast" = { "road.speed" = 90 }\n'))
    rows = []
    for spec in (a, b):
        pts = points(spec)
        tasks, _ = plan_mod.plan(spec, pts, fmu_dir)
        rows += [table.row(spec, pts[t.point], t, {"metrics": {"peak_zs": 0.1},
                                                   "status": "ok"}) for t in tasks]
    table.write(tmp_path / "t.parquet", rows, b, ["peak_zs"])
    back, _ = table.read(tmp_path / "t.parquet")
    assert sorted(r["speed"] for r in back) == ["30", "60", "fast", "slow"]
