"""The performance index J (fmus/metrics.py, docs/results.md, "Performance index J")."""

from __future__ import annotations

import pytest

from fmus.metrics import J_PARTS, performance_index


def _m(acc: float, zdef: float, ft: float) -> dict:
    return {"rms_zs_ddot": acc, "peak_zdef": zdef, "rms_F_tire": ft}


def test_reference_car_has_j_one_and_parts_are_ratios():
    ref = _m(0.5, 0.02, 150.0)
    assert performance_index(ref, ref) == {"J": 1.0, "zs_ddot": 1.0, "zdef": 1.0,
                                           "F_tire": 1.0}
    r = performance_index(_m(0.4, 0.03, 150.0), ref)
    assert r["zs_ddot"] == pytest.approx(0.8) and r["zdef"] == pytest.approx(1.5)
    assert r["J"] == pytest.approx((0.8 + 1.5 + 1.0) / 3)


@pytest.mark.parametrize("key", J_PARTS)
def test_a_reference_that_does_not_move_is_an_error(key):
    ref = _m(0.5, 0.02, 150.0)
    ref[key] = 0.0
    with pytest.raises(ValueError, match=f"reference {key} = 0.0"):
        performance_index(_m(0.4, 0.03, 150.0), ref)
