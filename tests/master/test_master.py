"""The fmpy master: connects, records, frees every FMU, also after an error."""

from __future__ import annotations

import os

import numpy as np
import pytest

from fmus.errors import MasterError
from master.engine import results
from master.engine.cosim import simulate
from master.engine.slave import Slave
from master.engine.system import Connection, Instance, System
from master.scenarios import passive_system


@pytest.fixture
def freed(monkeypatch):
    """Record every Slave's unzip folder and whether free() ran."""
    seen: list[Slave] = []
    orig_init, orig_free = Slave.__init__, Slave.free

    def init(self, *a, **k):
        seen.append(self)
        orig_init(self, *a, **k)

    def free(self):
        self.unzip_before_free = self.unzipdir
        orig_free(self)
        self.was_freed = True

    monkeypatch.setattr(Slave, "__init__", init)
    monkeypatch.setattr(Slave, "free", free)
    return seen


def _assert_all_freed(seen):
    assert seen
    for s in seen:
        assert getattr(s, "was_freed", False), s.name
        assert s.fmu is None
        if getattr(s, "unzip_before_free", None):  # shared per FMU file, kept until exit
            assert os.path.isfile(os.path.join(s.unzip_before_free, "modelDescription.xml"))


def test_connects_records_and_frees(fmu_dir, freed):
    res = simulate(passive_system(fmu_dir, 0.5), 2.0, 1e-3, sink=lambda *a: None)
    assert res.complete and res.names[0] == "time"
    assert {"road.zr", "road.zr_dot", "plant.zs", "plant.F_tire"} <= set(res.names)
    assert len(res.data) == 2001
    np.testing.assert_allclose(res["time"], np.arange(2001) * 1e-3, atol=1e-12)
    # the connection works: F_tire = kt (zus - zr) with the road's zr
    np.testing.assert_allclose(res["plant.F_tire"], 210000.0 * (res["plant.zus"] - res["road.zr"]),
                               atol=1e-9)
    assert res["road.zr"].max() == pytest.approx(0.03)
    _assert_all_freed(freed)


def test_jacobi_and_gauss_seidel_orders(fmu_dir):
    """Feed-forward road -> plant: Gauss-Seidel with the plant first reads zr(t), exactly
    like Jacobi; with the road first it reads zr(t + h), an O(h) coupling error."""
    quiet = {"sink": lambda *x: None}
    plant_first = passive_system(fmu_dir, 1.0)
    assert [i.name for i in plant_first.instances] == ["plant", "road", "fault"]
    a = simulate(plant_first, 3.0, 1e-3, **quiet)
    b = simulate(plant_first, 3.0, 1e-3, algorithm="jacobi", **quiet)
    np.testing.assert_array_equal(a["plant.zs"], b["plant.zs"])
    road_first = passive_system(fmu_dir, 1.0)
    road_first.instances.reverse()
    errs = []
    for h in (2e-3, 1e-3):
        c = simulate(road_first, 3.0, h, **quiet)
        d = simulate(plant_first, 3.0, h, **quiet)
        errs.append(np.max(np.abs(c["plant.zs"] - d["plant.zs"])))
    assert 0 < errs[1] < errs[0]
    assert errs[0] / errs[1] == pytest.approx(2.0, rel=0.1)  # first order in h


def test_out_of_range_start_value_is_refused_before_the_run(fmu_dir, freed):
    system = passive_system(fmu_dir, 0.5)
    system.instance("plant").start_values["ms"] = -315.0
    with pytest.raises(MasterError, match=r"plant\.ms = -315\.0 is outside its declared "
                                          r"range \[1e-06, inf\] kg") as e:
        simulate(system, 1.0, 1e-3, sink=lambda *a: None)
    assert e.value.result is not None and len(e.value.result.data) == 0
    _assert_all_freed(freed)


@pytest.mark.parametrize("value, text", [(True, "is not a Real"), ("0_5", "is a String"),
                                         (float("nan"), "finite")])
def test_wrongly_typed_start_value_is_refused(fmu_dir, freed, value, text):
    system = passive_system(fmu_dir, 0.5)
    system.instance("plant").start_values["ms"] = value
    with pytest.raises(MasterError, match=f"plant.ms \\(Real\\): .*{text}"):
        simulate(system, 1.0, 1e-3, sink=lambda *a: None)
    _assert_all_freed(freed)


def test_fmu_error_at_the_first_step_stops_cleanly_with_partial_results(fmu_dir, freed,
                                                                       tmp_path):
    system = passive_system(fmu_dir, 0.5)
    system.instance("plant").start_values["c_min"] = 6000.0  # in range, but above c_max
    logs = []
    with pytest.raises(MasterError) as e:
        simulate(system, 1.0, 1e-3, sink=lambda *a: logs.append(a))
    msg = str(e.value)
    assert "'plant'" in msg and "fmi2DoStep" in msg and "Discard" in msg
    assert "c_max = 5000.0 is not allowed" in msg and "t = 0 s" in msg
    part = e.value.result
    assert part is not None and not part.complete and part.metadata["error"] == msg
    assert len(part.data) == 1  # the initial point only
    results.write(part, tmp_path / "partial.csv")
    back = results.read_csv(tmp_path / "partial.csv")
    assert back.metadata["complete"] is False and len(back.data) == 1
    assert any(inst == "plant" and status == 3 for inst, status, _ in logs)
    _assert_all_freed(freed)


def test_missing_fmu_file_is_a_clear_error(fmu_dir, freed, tmp_path):
    system = passive_system(fmu_dir, 0.5)
    system.instance("road").fmu = tmp_path / "nope.fmu"
    with pytest.raises(MasterError, match="instance 'road': FMU file .*nope.fmu.* does not exist"):
        simulate(system, 1.0, 1e-3)
    _assert_all_freed([s for s in freed if s.name == "plant"])  # loaded first, must be freed


def test_corrupt_fmu_is_a_clear_error(fmu_dir, tmp_path):
    bad = tmp_path / "QuarterCar.fmu"
    bad.write_bytes(b"not a zip")
    system = passive_system(fmu_dir, 0.5)
    system.instance("plant").fmu = bad
    with pytest.raises(MasterError, match="instance 'plant': .* is not a readable FMU"):
        simulate(system, 1.0, 1e-3)


@pytest.mark.parametrize("conn, pattern", [
    (Connection("road.zr", "plant.nope"), "instance 'plant' has no variable 'nope'"),
    (Connection("road.zr", "plant.zs"), r"plant.zs has causality 'output', expected input"),
    (Connection("road.zr", "car.zr"), "unknown instance 'car'"),
    (Connection("road", "plant.zr"), "not of the form 'instance.variable'"),
])
def test_bad_connections_are_clear_errors(fmu_dir, freed, conn, pattern):
    system = passive_system(fmu_dir, 0.5)
    system.connections.append(conn)
    with pytest.raises(MasterError, match=pattern):
        simulate(system, 1.0, 1e-3)
    _assert_all_freed(freed)


def test_bad_step_and_stop_are_rejected(fmu_dir):
    system = passive_system(fmu_dir, 0.5)
    with pytest.raises(MasterError, match="communication step"):
        simulate(system, 1.0, 0.0)
    with pytest.raises(MasterError, match="not a whole number"):
        simulate(system, 1.0, 0.3)
    with pytest.raises(MasterError, match="algorithm"):
        simulate(system, 1.0, 1e-3, algorithm="newton")


def test_same_fmu_twice_in_one_system(fmu_dir):
    """Two instances of one FMU in one process (pythonfmu shares sys.modules)."""
    sys_ = System("two", [Instance("road", fmu_dir / "RoadProfile.fmu"),
                          Instance("road2", fmu_dir / "RoadProfile.fmu",
                                   {"bump_height": 0.05})],
                  outputs=["road.zr", "road2.zr"])
    res = simulate(sys_, 2.0, 1e-3)
    assert res["road.zr"].max() == pytest.approx(0.03)
    assert res["road2.zr"].max() == pytest.approx(0.05)


def test_csv_round_trip_is_exact(fmu_dir, tmp_path):
    res = simulate(passive_system(fmu_dir, 0.5), 1.5, 1e-3)
    results.write(res, tmp_path / "r.csv")
    back = results.read_csv(tmp_path / "r.csv")
    assert back.names == res.names
    for n in res.names:
        np.testing.assert_array_equal(back[n], res[n])
    assert back.metadata["complete"] is True


def test_repeated_runs_reuse_one_extracted_folder_per_fmu(fmu_dir, freed):
    """pythonfmu libraries are never unloaded: a fresh extraction per run would map a new
    copy each time (~290 KiB per cycle, benchmarks/bench_lifecycle.py)."""
    for _ in range(3):
        simulate(passive_system(fmu_dir, 0.5), 0.1, 1e-3, sink=lambda *a: None)
    folders = {s.unzip_before_free for s in freed}
    assert len(folders) == 3  # plant, road and fault, whatever the number of runs


def test_a_pool_resets_instances_between_runs_with_identical_results(fmu_dir, freed):
    """fmi2Reset instead of a new instance for repeated runs: same numbers, bit for bit."""
    from master.engine.slave import SlavePool

    fresh = simulate(passive_system(fmu_dir, 0.5), 1.5, 1e-3, sink=lambda *a: None)
    n_fresh = len(freed)
    with SlavePool() as pool:
        runs = [simulate(passive_system(fmu_dir, alpha), 1.5, 1e-3, sink=lambda *a: None,
                         pool=pool) for alpha in (1.0, 0.5, 0.5)]
        assert len(freed) - n_fresh == 3  # plant, road, fault instantiated once for 3 runs
        assert not any(getattr(s, "was_freed", False) for s in freed[n_fresh:])
    assert all(getattr(s, "was_freed", False) for s in freed)  # the pool frees on exit
    for res in runs[1:]:
        for name in fresh.names:
            np.testing.assert_array_equal(res[name], fresh[name])
    assert not np.array_equal(runs[0]["plant.zs"], fresh["plant.zs"])  # alpha did apply
