"""Bad input through fmpy: a clear logged message and fmi2Discard, never fmi2Fatal."""

from __future__ import annotations

import math

import pytest
from fmpy.fmi1 import FMICallException

from tests.fmu_driver import Driver

DISCARD = 2
ERROR = 3

BAD_PARAMETERS = [
    ("QuarterCar", {"ms": -315.0}, ["ms = -315.0", "> 0"]),
    ("QuarterCar", {"kt": 0.0}, ["kt = 0.0", "> 0"]),
    ("QuarterCar", {"c_min": 6000.0}, ["c_max = 5000.0", ">= c_min"]),
    ("QuarterCar", {"c_min": -1.0}, ["c_min = -1.0", ">= 0"]),
    ("QuarterCar", {"max_substep": 0.0}, ["max_substep = 0.0", "> 0"]),
    ("RoadProfile", {"speed": -30.0}, ["speed = -30.0", "> 0 km/h"]),
    ("RoadProfile", {"bump_height": math.nan}, ["bump_height = nan", "finite"]),
    ("PassiveDamper", {"c": -10.0}, ["c = -10.0", ">= 0"]),
    ("LpvFtcController", {"rho_min": 1.0, "rho_max": 0.5}, ["rho_max = 0.5", "> rho_min"]),
    ("LpvFtcController", {"mu": -1.0}, ["mu = -1.0", "(0.0, inf]"]),
    ("FafeEstimator", {"gamma": -1.0}, ["gamma = -1.0", "> 0"]),
    ("FafeEstimator", {"alpha0": 2.0}, ["alpha0 = 2.0", "[0, 1]"]),
    ("FafeEstimator", {"mode": 3}, ["mode = 3", "1 (paper) or 2 (sensors)"]),
    ("FafeEstimator", {"mode": 2, "T_alpha": -1.0}, ["T_alpha = -1.0", "> 0"]),
    ("FafeEstimator", {"mode": 2, "alpha0": -0.5}, ["alpha0 = -0.5", "[0, 1]"]),
]


@pytest.mark.parametrize("model, params, expected", BAD_PARAMETERS)
def test_bad_parameter_is_logged_and_discarded(fmu_dir, model, params, expected):
    with Driver(fmu_dir / f"{model}.fmu", params) as d:
        logged = d.refused_step(1e-3)
        errors = [m for status, m in logged if status == 3]
        assert errors, logged
        text = " ".join(errors)
        for piece in expected:
            assert piece in text, (piece, text)


@pytest.mark.parametrize("model, name, value, expected", [
    ("QuarterCar", "alpha", 1.5, "input alpha = 1.5 is outside the allowed range [0.0, 1.0] 1"),
    ("QuarterCar", "F_req", math.nan, "input F_req = nan is not allowed: must be finite"),
    ("QuarterCar", "zr", math.inf, "input zr = inf is not allowed: must be finite"),
    ("LpvFtcController", "alpha_hat", -0.1, "input alpha_hat = -0.1 is outside"),
    ("FafeEstimator", "zdef_dot", math.nan, "input zdef_dot = nan is not allowed"),
    ("PassiveDamper", "zdef_dot", 1e3, "input zdef_dot = 1000.0 is outside"),
])
def test_bad_input_is_discarded_and_recoverable(fmu_dir, model, name, value, expected):
    with Driver(fmu_dir / f"{model}.fmu") as d:
        d.step(1e-3)
        d.set(**{name: value})
        logged = d.refused_step(1e-3)
        assert any(expected in m for _, m in logged), logged
        # the discarded step did not advance: the driver's time did not either
        d.set(**{name: 0.0 if name != "alpha" else 1.0})
        d.step(1e-3)  # a valid input is accepted again


@pytest.mark.parametrize("h", [0.0, -1e-3, math.nan, math.inf])
def test_bad_step_size_is_discarded(fmu_dir, h):
    with Driver(fmu_dir / "QuarterCar.fmu") as d:
        with pytest.raises(FMICallException) as e:
            d.fmu.doStep(0.0, h)
        assert e.value.status == DISCARD
        assert any("communication step size" in m for _, _, m in d.log)


def test_setting_an_output_is_an_error_not_a_crash(fmu_dir):
    with Driver(fmu_dir / "QuarterCar.fmu") as d:
        with pytest.raises(FMICallException) as e:
            d.fmu.setReal(d.vr(["zs"]), [1.0])
        assert e.value.status == ERROR
        assert any("zs is an output and cannot be set" in m for _, _, m in d.log)
        d.step(1e-3)  # the rejected call changed nothing


def test_integer_access_with_a_wrong_reference_is_not_fatal(fmu_dir):
    with Driver(fmu_dir / "RoadProfile.fmu") as d:
        zr = d.vr(["zr"])[0]  # a Real
        with pytest.raises(FMICallException) as e:
            d.fmu.getInteger([zr])
        assert e.value.status == ERROR  # not fmi2Fatal
        assert any("fmi2GetInteger" in m and "zr, not an Integer" in m for _, _, m in d.log)
        d.step(1e-3)


def test_nan_input_is_transient(fmu_dir):
    """A NaN alpha_hat discards the controller's step; its request, computed at the last
    sample and held (no feed-through), stays what it was, and the next valid input is
    accepted again."""
    with Driver(fmu_dir / "LpvFtcController.fmu") as d:
        d.set(alpha_hat=0.5, zs_dot=0.1)
        d.step(1e-3)
        held = d.get("F_req")[0]
        d.set(alpha_hat=math.nan)
        assert d.get("F_req")[0] == held and math.isfinite(held)
        with pytest.raises(FMICallException):
            d.step(1e-3)
        assert d.get("F_req")[0] == held
        d.set(alpha_hat=0.5)
        d.step(1e-3)
        assert math.isfinite(d.get("F_req")[0])
