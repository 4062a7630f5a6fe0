"""Variable communication step: rollback, retries, reruns, accuracy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fmus.errors import MasterError
from master.engine.adaptive import simulate_adaptive, summary
from master.engine.cosim import simulate
from master.engine.fmi import stepping
from master.scenarios import bump_system

QUIET = {"sink": lambda *a: None}


def _observed() -> tuple[list[tuple[str, float, float]], object]:
    """The master's calls with every fmi2DoStep recorded as (instance, t, h)."""
    steps: list[tuple[str, float, float]] = []

    def do_step(slave, t: float, h: float) -> None:
        steps.append((slave.name, t, h))
        slave.fmu.doStep(t, h)

    return steps, stepping(do_step)


def test_fixed_ladder_equals_fixed_step_master(fmu_dir: Path) -> None:
    sys_ = bump_system(fmu_dir, 0.5, True, "b")
    a = simulate_adaptive(sys_, 1.2, h0=1e-3, h_min=1e-3, h_max=1e-3, **QUIET)
    f = simulate(sys_, 1.2, 1e-3, **QUIET)
    assert a.metadata["steps_rejected"] == 0 and a.metadata["steps_accepted"] == 1200
    for name in f.names:
        np.testing.assert_array_equal(a[name], f[name], err_msg=name)


def test_rejected_steps_are_rolled_back_and_retried(fmu_dir: Path) -> None:
    steps, calls = _observed()
    res = simulate_adaptive(bump_system(fmu_dir, 0.5, True, "b"), 1.3, rtol=1e-2,
                            h_min=5e-4, h_max=6.4e-2, calls=calls, **QUIET)
    m = res.metadata
    assert m["complete"] and m["steps_rejected"] > 0
    assert m["macro_steps"] == m["steps_accepted"] + m["steps_rejected"]
    t = res["time"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.3, abs=1e-12)
    assert np.all(np.diff(t) > 0) and len(t) == m["steps_accepted"] + 1
    plant = [(t0, h) for name, t0, h in steps if name == "plant"]
    assert len(plant) == m["macro_steps"]
    retried = [i for i in range(1, len(plant)) if plant[i][0] == plant[i - 1][0]]
    assert len(retried) == m["steps_rejected"]
    for i in retried:  # same start time, smaller step: the state was restored
        assert plant[i][1] < plant[i - 1][1]
    accepted = [plant[i] for i in range(len(plant))
                if i + 1 == len(plant) or plant[i + 1][0] != plant[i][0]]
    np.testing.assert_allclose([a + h for a, h in accepted], t[1:], rtol=0, atol=1e-12)
    assert "rejected and retried" in summary(res)


def test_rerun_is_bit_identical(fmu_dir: Path) -> None:
    kw = dict(rtol=1e-2, h_min=5e-4, h_max=6.4e-2, **QUIET)
    a = simulate_adaptive(bump_system(fmu_dir, 0.5, True, "b"), 1.3, **kw)
    b = simulate_adaptive(bump_system(fmu_dir, 0.5, True, "b"), 1.3, **kw)
    assert a.metadata["steps_rejected"] > 0
    for name in a.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_bad_options_and_clean_failure(fmu_dir: Path) -> None:
    sys_ = bump_system(fmu_dir, 0.5, True, "b")
    with pytest.raises(MasterError, match="whole number"):
        simulate_adaptive(sys_, 1.0001, h_min=1e-3, **QUIET)
    with pytest.raises(MasterError, match="h_min <= h0 <= h_max"):
        simulate_adaptive(sys_, 1.0, h0=1.0, h_max=0.1, **QUIET)
    sys_.instance("plant").start_values["ms"] = -1.0  # invalid: fails at the first step
    with pytest.raises(MasterError) as err:
        simulate_adaptive(sys_, 1.0, **QUIET)
    assert err.value.result is not None and not err.value.result.complete


@pytest.mark.slow
def test_accuracy_against_reference(fmu_dir: Path) -> None:
    from master.app.convergence import reference

    ref = reference(0.5, "ftc")
    sys_ = bump_system(fmu_dir, 0.5, True, "b")
    fixed = simulate(sys_, 6.0, 1e-3, **QUIET)
    ada = simulate_adaptive(sys_, 6.0, rtol=1e-2, h_min=5e-4, h_max=1e-3, **QUIET)

    def err(r, key, col):
        return float(np.max(np.abs(r[col] - np.interp(r["time"], ref["t"], ref[key]))))

    for key, col in (("zs", "plant.zs"), ("zdef", "plant.zdef")):
        assert err(ada, key, col) <= err(fixed, key, col)
    # The controller samples at every communication point and holds its request, so the
    # adaptive master's half steps move its samples: alpha_hat's largest deviation (during
    # the bump) was 0.071 against 0.060 at a fixed 1 ms when measured.
    assert err(ada, "alpha_hat", "estimator.alpha_hat") <= 1.25 * err(
        fixed, "alpha_hat", "estimator.alpha_hat")


@pytest.mark.parametrize("atol", [0.0, -1.0, float("nan")])
def test_absolute_tolerance_must_be_usable(fmu_dir, atol):
    """atol = 0 makes 0/0 = NaN estimates for an input at rest."""
    from master.engine.adaptive import simulate_adaptive
    from master.scenarios import passive_system

    with pytest.raises(MasterError, match="atol"):
        simulate_adaptive(passive_system(fmu_dir, 0.5), 0.1, rtol=1e-3, atol=atol)
