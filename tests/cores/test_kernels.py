"""The compiled kernels (fmus/core/_kernels.c) against the Python reference code.

Bit-identical where the Python is scalar code (plant, sensors-mode estimator, controller
observer); within stated tolerances where it is numpy linear algebra (the paper-mode
estimator's filters, the LPV law's filter update), whose summation order differs.
"""

from __future__ import annotations

import math
import os
import random
import subprocess
import sys

import numpy as np
import pytest

from fmus.core import native
from fmus.core.design import Design
from fmus.core.model import TABLE1
from tests.paths import ROOT


def _artifact() -> Design:
    from synthesis.artifact import load

    return load()


def test_the_kernels_are_compiled_and_loaded() -> None:
    """`pip install -e .` compiles them (setup.py); without them every run is several
    times slower, so their absence is a failure here, not a silent fallback."""
    assert native.KERNELS is not None, native.REASON
    assert native.KERNELS.__file__.startswith(str(ROOT / "fmus" / "core"))


@pytest.fixture
def pure(monkeypatch):
    """Construct a core on the Python reference code (cores take KERNELS when built)."""
    def make(factory, *a, **kw):
        monkeypatch.setattr(native, "KERNELS", None)
        try:
            return factory(*a, **kw)
        finally:
            monkeypatch.undo()
    return make


def _inputs(n: int = 6000, h: float = 1e-3, seed: int = 3):
    """A quarter car on a quiet, then sinusoidal, then bumpy road, its damper leaking half
    its force from 3 s, with requests that jump; measured by the default Sensors core:
    [(zdef_m, zs_ddot_m, zus_ddot_m, F_req)] per sample (both learning gates crossed)."""
    from fmus.core.quarter_car import QuarterCar
    from synthesis.closed_loop import sensors_core, step_and_measure

    rnd = random.Random(seed)
    plant, sens = QuarterCar(TABLE1), sensors_core({"seed": seed})
    out, F, offset = [], 0.0, 0.0
    for k in range(n):
        t = k * h
        w1, w2 = 2 * math.pi * 1.3, 2 * math.pi * 7.0
        on = t > 1.0
        zr = on * (0.02 * math.sin(w1 * t) + 0.004 * math.sin(w2 * t))
        zr_dot = on * (0.02 * w1 * math.cos(w1 * t) + 0.004 * w2 * math.cos(w2 * t))
        if rnd.random() < 0.02:
            offset = rnd.uniform(-400.0, 400.0)
        y = step_and_measure(plant, sens, h, zr, zr_dot, F, 0.5 if t >= 3.0 else 1.0)
        out.append((*y, F))
        x = plant.x
        F = 1500.0 * (x[1] - x[3]) + offset
    return out


@pytest.mark.slow
def test_plant_kernel_equals_the_python_stages_bit_for_bit(pure) -> None:
    from fmus.core.quarter_car import QuarterCar

    rnd = random.Random(5)
    for _ in range(400):
        x0 = tuple(rnd.uniform(-0.05, 0.05) for _ in range(4))
        sub = rnd.choice([2e-4, 1e-4, 3e-3])
        a, b = QuarterCar(TABLE1, sub, x0), pure(QuarterCar, TABLE1, sub, x0)
        assert a._k is not None and b._k is None
        for _ in range(5):
            args = (rnd.choice([5e-4, 1e-3, 2e-3, 6.4e-2]), rnd.uniform(-0.03, 0.03),
                    rnd.uniform(-1.0, 1.0), rnd.uniform(-3e3, 3e3),
                    rnd.choice([1.0, 0.5, 0.0, rnd.random()]))
            a.step(*args)
            b.step_reference(*args)
            assert a.x == b.x and a.road_age == b.road_age


def test_observer_kernel_equals_python_bit_for_bit(pure) -> None:
    from fmus.core.suspension_observer import SuspensionObserver

    a, b = SuspensionObserver(TABLE1), pure(SuspensionObserver, TABLE1)
    assert a._k is not None and b._k is None
    for zdef_m, zs_m, zus_m, _ in _inputs(3000):
        assert a.update(1e-3, zdef_m, zs_m, zus_m) == b.update(1e-3, zdef_m, zs_m, zus_m)
    assert a.get_state() == b.get_state()  # the biases and the covariance too


def test_sensors_mode_estimator_kernel_equals_python_bit_for_bit(pure) -> None:
    """Every output at every sample and the saved state at the end identical; a state
    saved from the compiled core and restored into a Python one (and back) continues
    identically; both learning gates are crossed on the way."""
    from fmus.core.fafe_sensors import OUTPUTS, SensorFafeEstimator

    design, h = _artifact().observer.sensors, 1e-3
    i_learning = OUTPUTS.index("learning")
    a, b = SensorFafeEstimator(design, TABLE1), pure(SensorFafeEstimator, design, TABLE1)
    assert a._k is not None and b._k is None
    learning, jumps = set(), 0
    samples = _inputs()
    for k, (zdef_m, zs_m, zus_m, F) in enumerate(samples):
        jumps += k > 0 and F != samples[k - 1][3]
        a.step(h, zdef_m, zs_m, zus_m, F)
        b.step(h, zdef_m, zs_m, zus_m, F)
        oa, ob = a.outputs(F), b.outputs(F)
        assert oa == ob, k
        learning.add(oa[i_learning])
        if k == 4000:  # the compiled core's state into a Python core and back
            c = pure(SensorFafeEstimator, design, TABLE1)
            c.set_state(a.get_state())
            a.set_state(c.get_state())
            b = c
    assert a.get_state() == b.get_state()
    assert learning == {0.0, 1.0} and jumps > 50
    assert abs(a.alpha_hat - 0.5) < 0.1  # it did learn the leak


def test_paper_estimator_kernel_equals_the_operator_filters(pure) -> None:
    """The three filters written out on full (s, P) against the precomputed-operator form:
    states and covariances within 1e-9 of their scale after every sample (each sample
    from the same state), the road flag identical."""
    from fmus.core.fafe import FafeEstimator

    art = _artifact()
    p = art.parameters
    a, b = FafeEstimator(art.observer, p), pure(FafeEstimator, art.observer, p)
    assert a._k is not None and b._k is None
    rnd = random.Random(2)
    for k in range(3000):
        t = k * 1e-3
        zdef = 0.01 * math.sin(9.0 * t) + (0.02 if 1.0 < t < 1.5 else 0.0)
        zdef_dot = 0.09 * math.cos(9.0 * t) + rnd.gauss(0.0, 0.01)
        F = rnd.uniform(-1500.0, 1500.0)
        a.step(1e-3, zdef, zdef_dot, F)
        b.step(1e-3, zdef, zdef_dot, F)
        sa, sb = a.get_state(), b.get_state()
        assert sa["hold"] == sb["hold"], k
        for key in ("s", "P", "s_det", "P_det", "s_road", "P_road"):
            va, vb = np.array(sa[key]), np.array(sb[key])
            assert np.max(np.abs(va - vb)) <= 1e-9 * max(np.max(np.abs(vb)), 1e-12), (k, key)
        a.set_state(sb)  # the same state again: each sample is checked alone
        assert a.outputs(zdef, zdef_dot, F) == b.outputs(zdef, zdef_dot, F)


@pytest.mark.parametrize("ft", [True, False])
def test_law_kernel_equals_python(pure, ft) -> None:
    """The LPV law's sample (filter update, FTC schedule, eq. 13-14 scheduling,
    anti-windup and travel guard): outputs within 1e-9 relative (1e-9 N absolute) of the
    Python sample's, from the same state at every sample; the schedule's state identical."""
    from fmus.core.lpv_controller import CompensationSchedule, LpvController

    c = _artifact().controller
    rnd = random.Random(7)
    for schedule in (None, CompensationSchedule):
        def make(schedule=schedule):
            return LpvController(c, TABLE1, mu=50.0, rho_min=c.rho_min,
                                 rho_max=c.rho_max, fault_tolerant=ft,
                                 schedule=schedule() if schedule else None)
        a, b = make(), pure(make)
        assert a._k is not None and a._cfg is not None and b._k is None
        clamps = guards = 0
        for _ in range(3000):
            x = [rnd.gauss(0.0, s) for s in (0.01, 0.2, 0.002, 0.5)]
            zs_ddot, alpha_hat = rnd.gauss(0.0, 2.0), rnd.uniform(0.0, 1.0)
            a.step(1e-3, x, zs_ddot, alpha_hat)
            b.step(1e-3, x, zs_ddot, alpha_hat)
            for u, v in zip(a.outputs() + (a.kappa,), b.outputs() + (b.kappa,)):
                assert abs(u - v) <= 1e-9 * abs(v) + 1e-9
            assert a.schedule.get_state() == b.schedule.get_state()
            clamps += a.eps > 0.0
            guards += x[1] - x[3] > a.v_guard
            a.set_state(b.get_state())
        assert clamps > 100  # the anti-windup and the rho scheduling are exercised
        assert guards > 100  # and the travel guard


@pytest.mark.parametrize("config", ["paper", "realistic"])
def test_closed_loop_runs_agree_with_the_python_code(monkeypatch, config) -> None:
    """A whole bump run (LPV-FTC, alpha = 0.5) on the kernels and on the Python code: every
    signal within 1e-9 of its scale (the affine plant map, the numpy filters round
    differently; nothing else differs)."""
    from synthesis.closed_loop import simulate

    art = _artifact()
    fast = simulate(art, alpha=0.5, mode="ftc", config=config)
    monkeypatch.setattr(native, "KERNELS", None)
    slow = simulate(art, alpha=0.5, mode="ftc", config=config)
    for key, v in slow.items():
        scale = max(float(np.max(np.abs(v))), 1e-12)
        assert float(np.max(np.abs(fast[key] - v))) <= 1e-9 * scale, key


def test_an_fmu_says_when_its_kernels_did_not_load(tmp_path) -> None:
    """SFTC_PURE_PYTHON=1 in the host's environment: the FMU runs its Python code and says
    so through the FMI logger (a warning naming the reason); without it, no such line."""
    from fmus.build import DEFAULT_OUT, build_all

    fmu = build_all(DEFAULT_OUT, models=["QuarterCar"])["QuarterCar"]
    code = ("import sys; from fmpy import simulate_fmu; "
            f"simulate_fmu({str(fmu)!r}, stop_time=0.01, output_interval=1e-3, "
            "debug_logging=False, logger=lambda *a: print(a[-1].decode(), flush=True))")
    for env, expected in (({"SFTC_PURE_PYTHON": "1"}, True), ({}, False)):
        e = {k: v for k, v in os.environ.items() if k != "SFTC_PURE_PYTHON"} | env
        out = subprocess.run([sys.executable, "-c", code], env=e, capture_output=True,
                             text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        said = "compiled kernels did not load (SFTC_PURE_PYTHON is set)" in out.stdout
        assert said == expected, out.stdout + out.stderr



def test_expm_kernel_equals_the_numpy_taylor_series(pure) -> None:
    """The matrix exponential behind every ZOH (the LPV law's at each new rho): the same
    scaling, squaring and degree-18 Taylor series in C; within 1e-12 of the numpy code's
    scale over norms from 1e-2 to 30 (the squarings amplify the summation order's
    rounding: 1.2e-13 seen at 30 x 11); and exp(M) exp(-M) = I where that product is well
    conditioned (entries up to 0.3)."""
    from fmus.core import lpv_controller

    rng = np.random.default_rng(4)
    for scale in (0.01, 0.3, 3.0, 30.0):
        for n in (1, 5, 11):
            M = rng.normal(size=(n, n)) * scale
            a = lpv_controller.expm(M)
            b = pure(lpv_controller.expm, M)
            assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), (scale, n)
            if scale <= 0.3:
                ident = a @ lpv_controller.expm(-M)
                assert np.max(np.abs(ident - np.eye(n))) < 1e-12
