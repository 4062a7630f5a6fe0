"""BaselineController FMU, driven through fmpy: each law's response on the observer's
estimate it reports, FTC against nominal, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description

from fmus.core.baseline_laws import LAW_IDS, LAWS, BaselineGains, BaselineLaw, FtcLayer
from fmus.core.controller_ecu import ControllerEcu
from fmus.core.lpv_controller import CompensationSchedule
from fmus.core.model import TABLE1, project
from fmus.core.suspension_observer import SuspensionObserver
from tests.fmu_driver import Driver

SENSORS = ("zdef_m", "zs_ddot_m", "zus_ddot_m")
X_HAT = ("zdef_hat", "zs_dot_hat", "zt_hat", "zus_dot_hat")


def _ctrl(fmu_dir, **params):
    return Driver(fmu_dir / "BaselineController.fmu", params)


def _samples(n: int, seed: int = 4) -> np.ndarray:
    """Sensor samples of a car on a rough road: a 1.5 Hz body, a 12 Hz wheel, noise."""
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(seed)
    zdef = 0.01 * np.sin(2 * np.pi * 1.5 * t) + 0.002 * np.sin(2 * np.pi * 12 * t)
    acc = -0.9 * np.sin(2 * np.pi * 1.5 * t + 0.3)
    acc_us = 11.0 * np.sin(2 * np.pi * 12 * t)
    return np.column_stack([zdef, acc, acc_us]) + rng.normal(size=(n, 3)) * [1e-4, 0.05, 0.2]


def test_no_output_has_direct_feed_through(fmu_dir):
    md = read_model_description(str(fmu_dir / "BaselineController.fmu"))
    assert md.outputs and all(not o.dependencies for o in md.outputs)
    with _ctrl(fmu_dir, law=1) as d:
        d.set(zdef_m=0.01, zs_ddot_m=1.0, zus_ddot_m=-3.0)
        assert d.get("F_req", "Fd") == [0.0, 0.0]
        d.step(1e-3)
        first = d.get("F_req", "Fd")
        d.set(zdef_m=-0.01, zs_ddot_m=-1.0)
        assert d.get("F_req", "Fd") == first


@pytest.mark.parametrize("law", list(LAWS))
def test_each_law_is_its_core_on_the_observer(fmu_dir, law):
    """The FMU's outputs are the core's (the same observer and law), bit for bit, and the
    request is the law's force on the x_hat it reports, clipped onto D."""
    name = LAWS[law]
    ecu = ControllerEcu(BaselineLaw(name, TABLE1, BaselineGains(), FtcLayer(TABLE1, False)),
                        TABLE1, "sensors", SuspensionObserver(TABLE1))
    with _ctrl(fmu_dir, law=law) as d:
        for y in _samples(600):
            d.set(**dict(zip(SENSORS, y)), alpha_hat=0.6)
            d.step(1e-3)
            ecu.sample_sensors(1e-3, *y, 0.6)
            F, Fd, *x = d.get("F_req", "Fd", *X_HAT)
            assert [F, Fd, *x] == [*ecu.law.outputs(), *ecu.x_hat]
            v = x[1] - x[3]
            assert F == pytest.approx(project(Fd, v, TABLE1), abs=1e-9)
            if name in ("skyhook-onoff", "add", "sh-add"):
                assert min(abs(F - TABLE1.c_min * v), abs(F - TABLE1.c_max * v)) < 1e-9


def test_skyhook_force_follows_the_body_velocity_estimate(fmu_dir):
    """Skyhook: Fd = c_sky zs_dot_hat exactly, whatever the gain."""
    with _ctrl(fmu_dir, law=LAW_IDS["skyhook"], c_sky=2500.0) as d:
        for y in _samples(300):
            d.set(**dict(zip(SENSORS, y)))
            d.step(1e-3)
            Fd, vs = d.get("Fd", "zs_dot_hat")
            assert Fd == pytest.approx(2500.0 * vs, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("law", [LAW_IDS["skyhook"], LAW_IDS["lq"]])
def test_ftc_compensates_the_estimate_and_nominal_ignores_it(fmu_dir, law):
    """ftc_law 2 (full compensation): F_req = proj_{alpha_hat D}(Fd) / alpha_hat; the
    nominal law's request does not depend on alpha_hat."""
    runs = {}
    for ftc, ah in ((False, 1.0), (False, 0.5), (True, 0.5)):
        rows = []
        with _ctrl(fmu_dir, law=law, fault_tolerant=ftc, ftc_law=2) as d:
            for y in _samples(400):
                d.set(**dict(zip(SENSORS, y)), alpha_hat=ah)
                d.step(1e-3)
                rows.append(d.get("F_req", "Fd", "kappa", "zs_dot_hat", "zus_dot_hat"))
        runs[ftc, ah] = np.array(rows)
    np.testing.assert_array_equal(runs[False, 0.5], runs[False, 1.0])
    ftc = runs[True, 0.5]
    assert np.all(ftc[:, 2] == 1.0) and np.all(runs[False, 0.5][:, 2] == 0.0)
    for F, Fd, _, vs, vus in ftc:
        assert F == pytest.approx(project(Fd, vs - vus, TABLE1, 0.5) / 0.5, abs=1e-9)


@pytest.mark.parametrize("params, expected", [
    ({"law": 8}, "law = 8 is not allowed"),
    ({"law": 4, "beta": 2.0}, "beta"),
    ({"ftc_law": 3}, "ftc_law = 3 is not allowed"),
    ({"sigma_zdef": 0.0}, "sigma_zdef = 0.0 is not allowed"),
])
def test_bad_parameters_are_logged_and_discarded(fmu_dir, params, expected):
    with _ctrl(fmu_dir, **params) as d:
        logged = d.refused_step(1e-3)
        assert any(expected in m for status, m in logged if status == 3), logged


def test_full_compensation_schedule_is_the_lpv_controllers():
    """The FTC layer's schedules are the LPV controller's classes, not copies."""
    from fmus.core import lpv_controller

    layer = FtcLayer(TABLE1, True, CompensationSchedule())
    assert type(layer.schedule) is lpv_controller.CompensationSchedule
    assert type(FtcLayer(TABLE1, True).schedule) is lpv_controller.ExcitationSchedule
    assert math.isclose(FtcLayer(TABLE1, True).alpha_floor, lpv_controller.ALPHA_FLOOR)
