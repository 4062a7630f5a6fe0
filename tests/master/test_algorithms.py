"""The coupling schemes and the lean stepping loop: convergence, reruns, exactness."""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from master.engine.adaptive import simulate_adaptive
from master.engine.cosim import simulate
from master.engine.results import Result
from master.engine.slave import Slave
from master.engine.system import Connection, System
from master.scenarios import bump_system, passive_system
from tests.joseph_kf import joseph_step

QUIET = {"sink": lambda *a: None}


def test_jacobi_and_gauss_seidel_converge_to_the_same_answer(fmu_dir: Path) -> None:
    """The two schemes differ by an O(h) coupling error: on the bump (LPV nominal, the
    estimator out of the loop) max |zs_J - zs_GS| halves with the step."""
    diffs = []
    for h in (2e-3, 1e-3, 5e-4):
        gs = simulate(bump_system(fmu_dir, 0.5, False, "gs"), 3.0, h, **QUIET)
        ja = simulate(bump_system(fmu_dir, 0.5, False, "j"), 3.0, h, algorithm="jacobi",
                      **QUIET)
        k = round(2e-3 / h)  # the common 2 ms grid
        np.testing.assert_array_equal(gs["time"][::k], ja["time"][::k])
        diffs.append(float(np.max(np.abs(gs["plant.zs"][::k] - ja["plant.zs"][::k]))))
    assert 0 < diffs[2] < diffs[1] < diffs[0] < 1e-3
    for coarse, fine in zip(diffs, diffs[1:]):
        assert coarse / fine == pytest.approx(2.0, rel=0.25)  # first order in h


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi", "adaptive"])
def test_reruns_are_bit_identical(fmu_dir: Path, algorithm: str) -> None:
    def run() -> Result:
        system = bump_system(fmu_dir, 0.5, True, "b")
        if algorithm == "adaptive":
            return simulate_adaptive(system, 2.0, rtol=1e-2, h_min=5e-4, h_max=3.2e-2,
                                     **QUIET)
        return simulate(system, 2.0, 1e-3, algorithm=algorithm, **QUIET)

    a, b = run(), run()
    assert a.names == b.names and len(a.data) == len(b.data)
    for name in a.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    if algorithm == "adaptive":
        assert a.metadata["steps_rejected"] > 0
        for k in ("steps_accepted", "steps_rejected", "steps_forced"):
            assert a.metadata[k] == b.metadata[k]


def _naive(system: System, stop: float, h: float, jacobi: bool) -> dict[str, np.ndarray]:
    """The plain master: every link read and written with fmpy's getReal / setReal each
    time, every instance read for every record. The lean loop must equal it bit for bit."""
    slaves = {i.name: Slave(i.name, i.fmu, lambda *a: None) for i in system.instances}
    try:
        for i in system.instances:
            s = slaves[i.name]
            s.fmu.setupExperiment(startTime=0.0, stopTime=stop)
            s.fmu.enterInitializationMode()
            s.initialized = True
            for k, v in i.start_values.items():
                s.set_value(k, v)
        for s in slaves.values():
            s.fmu.exitInitializationMode()
        links = []  # (dst, [(src, src vr, dst vr)]) in stepping order
        for i in system.instances:
            ls = []
            for c in system.connections:
                (si, sv), (di, dv) = Connection.split(c.src), Connection.split(c.dst)
                if di == i.name:
                    ls.append((slaves[si], slaves[si].variable(sv).valueReference,
                               slaves[di].variable(dv).valueReference))
            links.append((slaves[i.name], ls))
        refs = system.recorded()
        rec = [(slaves[Connection.split(r)[0]], slaves[Connection.split(r)[0]].variable(
            Connection.split(r)[1]).valueReference) for r in refs]

        def exchange(dst, ls):
            for src, svr, dvr in ls:
                dst.fmu.setReal([dvr], src.fmu.getReal([svr]))

        rows = []
        t = 0.0
        for dst, ls in links:
            exchange(dst, ls)
        rows.append([t] + [s.fmu.getReal([vr])[0] for s, vr in rec])
        for k in range(round(stop / h)):
            for dst, ls in links:
                if not jacobi:
                    exchange(dst, ls)
                dst.fmu.doStep(t, h)
            t = (k + 1) * h
            for dst, ls in links:
                exchange(dst, ls)
            rows.append([t] + [s.fmu.getReal([vr])[0] for s, vr in rec])
        table = np.array(rows)
        return {name: table[:, j] for j, name in enumerate(["time"] + refs)}
    finally:
        for s in slaves.values():
            s.free()


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_lean_exchange_equals_the_naive_master(fmu_dir: Path, algorithm: str) -> None:
    """Read once per change, set only when a source changed: bit-identical results."""
    system = bump_system(fmu_dir, 0.5, True, "b")
    lean = simulate(system, 1.3, 1e-3, algorithm=algorithm, **QUIET)
    naive = _naive(system, 1.3, 1e-3, algorithm == "jacobi")
    assert lean.metadata["fmi_calls_per_step"] > 0  # the compiled step program ran
    assert list(lean.names) == list(naive)
    for name in lean.names:
        np.testing.assert_array_equal(lean[name], naive[name], err_msg=name)


def test_recorded_feedthrough_output_sees_the_inputs_set_after_the_step(fmu_dir) -> None:
    res = simulate(passive_system(fmu_dir, 0.5), 2.0, 1e-3, **QUIET)
    np.testing.assert_array_equal(res["plant.F_tire"],
                                  210000.0 * (res["plant.zus"] - res["road.zr"]))


def _estimator():
    from fmus.core.fafe import FafeEstimator
    from synthesis.artifact import load

    d = load()
    return FafeEstimator(d.observer, d.parameters)


def test_estimator_equals_the_joseph_form_filters_one_by_one() -> None:
    """The estimator runs its three Kalman filters as one Riccati difference equation with
    precomputed operators (fmus/core/fafe.py); the filters one by one, correction in Joseph
    form then prediction, symmetrised (the estimator before it), agree to rounding: states
    and covariances within 1e-9 of their scale, the road flag identical."""
    from fmus.core.fafe import N

    est, ref = _estimator(), _estimator()

    def kf(s, P, y, R, h, Fc, smooth):
        return joseph_step(ref, s, P, y, R, h, Fc, smooth)

    t = ref.tuning
    st = ref.get_state()
    filters = {k: (np.array(st[f"s{k}"]), np.array(st[f"P{k}"])) for k in ("", "_det", "_road")}
    hold, flagged, clipped = 0.0, False, False
    for k in range(400):
        h = (1e-3, 5e-4, 2e-3)[k % 3]
        y = (0.02 * math.sin(k / 9) * (k > 100), 0.3 * math.cos(k / 4) * (100 < k < 250))
        F_req = 800.0 * math.sin(k / 6) * (1.0 + 30.0 * (250 < k < 300))
        est.step(h, *y, F_req)
        # the reference, filter by filter
        Fc = ref.healthy_force(y[1], F_req)
        R = np.diag([t["r_zdef"] ** 2, t["r_zdef_dot"] ** 2]) * (1e-3 / h)
        sd = filters["_det"][0]
        z = ((y[0] - sd[0]) / t["r_zdef"]) ** 2 + ((y[1] - sd[1]) / t["r_zdef_dot"]) ** 2
        if z > t["z_gate"]:
            hold = t["t_hold"] + h
        det = kf(*filters["_det"], y, R, h, Fc, False)
        road = kf(*filters["_road"], y, R, h, Fc, True)
        out = road if hold > 0.0 else kf(*filters[""], y, R, h, Fc, False)
        flagged = flagged or hold > 0.0
        hold = hold - h if hold - h > 1e-6 * h else 0.0
        filters = {"": out, "_det": det, "_road": road}
        got = est.get_state()
        assert got["hold"] == hold, k
        for key, (s, P) in filters.items():
            clipped = clipped or s[N - 1] in (0.0, 1.0)
            for name, want in ((f"s{key}", s), (f"P{key}", P)):
                have = np.array(got[name])
                scale = np.max(np.abs(want))
                assert np.max(np.abs(have - want)) <= 1e-9 * scale, (k, name)
    assert flagged and clipped  # both branches (road flagged or not), and the projection


def test_estimator_state_is_plain_data_and_restores_exactly() -> None:
    est = _estimator()
    for k in range(50):
        est.step(1e-3, 0.01 * math.sin(k / 7), 0.1 * math.cos(k / 5), 300.0 * math.sin(k / 3))
    state = est.get_state()
    blob = json.dumps(state)  # JSON-able: what serializeFMUstate stores
    est.step(4e-3, 0.01, 0.1, 100.0)
    after = est.get_state()
    est.set_state(json.loads(blob))
    est.step(4e-3, 0.01, 0.1, 100.0)
    assert est.get_state() == after


def test_fast_real_access_never_raises_out_of_a_callback(fmu_dir: Path) -> None:
    """get_real / set_real with a bad value reference: NaN, a log line whose category makes
    the loader return fmi2Error for that call, nothing changed; never an exception (which
    would be fmi2Fatal)."""
    from fmus.build import ARTIFACT
    from fmus.slaves.base import CALL_ERROR
    from fmus.slaves.quarter_car import QuarterCarSlave

    s = QuarterCarSlave(instance_name="q", resources=str(ARTIFACT.parent))
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    vr = {v.name: k for k, v in s.vars.items()}
    s.set_real([vr["zr"]], [0.01])
    assert s.get_real([vr["zr"], vr["F_tire"]]) == [0.01, 210000.0 * (0.0 - 0.01)]
    out = s.get_real([vr["zs"], 999])
    assert out[0] == 0.0 and math.isnan(out[1])
    assert [m.category for m in s.log_queue] == [CALL_ERROR]
    assert "value reference 999 is not declared" in s.log_queue[0].msg
    assert s.do_step(0.0, 1e-3) is True  # the rejected call changed nothing
    s2 = QuarterCarSlave(instance_name="q2", resources=str(ARTIFACT.parent))
    s2.set_real([999, -10], [1.0, 0.5])  # -10: pythonfmu's view of 4294967286
    assert s2._error is None and s2.alpha == 1.0
    msgs = " ".join(m.msg for m in s2.log_queue)
    assert "value reference 999 " in msgs and "value reference 4294967286 " in msgs


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "master", *args], capture_output=True,
                          text=True, timeout=600)


@pytest.mark.slow
def test_cli_adaptive_run_has_statistics_on_screen_and_in_metadata(tmp_path, fmu_dir):
    out = tmp_path / "p"
    r = _cli("run", "passive", "--out", str(out), "--fmus", str(fmu_dir), "--stop", "2",
             "--algorithm", "adaptive", "--rtol", "1e-2", "--atol", "1e-9", "--h-min", "5e-4",
             "--h-max", "0.032", "--order", "derived")
    assert r.returncode == 0, r.stderr
    assert "steps accepted" in r.stderr and "rejected and retried" in r.stderr
    meta = json.loads((out / "passive_cmin.json").read_text())
    assert meta["algorithm"] == "adaptive (gauss-seidel)" and meta["rtol"] == 0.01
    assert meta["steps_accepted"] > 0 and meta["step_max"] <= 0.032
    assert meta["order"] == "derived" and meta["stepping_order"] == ["plant", "road", "fault"]
    q = _cli("run", "passive", "--out", str(tmp_path / "q"), "--fmus", str(fmu_dir), "--stop",
             "1", "--algorithm", "adaptive", "--rtol", "1e-3", "--atol",
             "*=1e-6,plant.zr_dot=1e-5", "--quiet")
    assert q.returncode == 0, q.stderr
    assert q.stderr == ""


@pytest.mark.slow
def test_cli_algorithm_options_and_order_command(tmp_path, fmu_dir):
    r = _cli("run", "passive", "--out", str(tmp_path), "--fmus", str(fmu_dir), "--stop", "1",
             "--algorithm", "jacobi", "--quiet")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "passive_cmin.json").read_text())["algorithm"] == "jacobi"
    bad = _cli("run", "passive", "--out", str(tmp_path), "--fmus", str(fmu_dir), "--rtol", "1")
    assert bad.returncode == 1 and "only with --algorithm adaptive" in bad.stderr
    bad = _cli("run", "passive", "--out", str(tmp_path), "--fmus", str(fmu_dir),
               "--algorithm", "adaptive", "--rtol", "1e-3", "--atol", "plant.nope=1")
    assert bad.returncode == 1 and "unknown inputs ['plant.nope']" in bad.stderr
    bad = _cli("run", "passive", "--out", str(tmp_path), "--fmus", str(fmu_dir),
               "--algorithm", "adaptive")  # defaults that deliver no stated accuracy
    assert bad.returncode == 1 and "needs explicit --rtol and --atol" in bad.stderr
    o = _cli("order", "bump", "--fmus", str(fmu_dir))
    assert o.returncode == 0, o.stderr
    assert "Gauss-Seidel order: plant, estimator, controller, road" in o.stdout
    assert "cycle broken here" in o.stdout and "run ftc: same connections" in o.stdout


def test_sensor_noise_drawn_in_blocks_equals_draws_one_sample_at_a_time() -> None:
    """The Sensors core draws its normals BLOCK samples at a time: the noise of every
    sample, and the generator state it saves, are those of drawing three normals per
    sample (the code before); a saved state restored mid-block continues identically."""
    from fmus.core.sensors import BLOCK, Sensors

    sigma, seed = (1e-4, 0.05, 0.5), 42
    core = Sensors(sigma, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), seed)
    ref = np.random.Generator(np.random.PCG64(seed))
    rnd = random.Random(1)
    for k in range(2 * BLOCK + 300):
        h = 1e-3 if k < BLOCK else rnd.choice([5e-4, 1e-3, 2e-3])
        if k:
            core.step(h)
        scale = math.sqrt(1e-3 / (1e-3 if k == 0 else h))
        z = ref.standard_normal(3)
        assert core.noise == tuple(s * scale * float(v) for s, v in zip(sigma, z)), k
        if k in (5, BLOCK - 1, BLOCK, BLOCK + 77):
            state = core.get_state()
            assert state["rng"] == ref.bit_generator.state
            other = Sensors(sigma, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 7)
            other.set_state(state)
            core = other
