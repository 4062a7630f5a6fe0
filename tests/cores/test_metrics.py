"""fmus/metrics.py: settle time, time-weighted RMS on any grid."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.metrics import rms, settle_time, signal_metrics, time_mean

T = np.linspace(0.0, 6.0, 6001)


def test_settle_time_always_inside_is_the_first_sample():
    assert settle_time(T, np.full_like(T, 0.52), 0.5) == 0.0


def test_settle_time_is_the_last_entry_into_the_band_not_the_first():
    est = np.full_like(T, 0.5)
    est[T < 1.0] = 1.0  # outside until 1 s
    est[(T > 2.0) & (T < 2.5)] = 0.3  # leaves the band again, re-enters after 2.5 s
    assert settle_time(T, est, 0.5) == pytest.approx(2.5, abs=1.01e-3)
    assert settle_time(T, est, 0.5) > 2.0


def test_settle_time_never_settles_is_none():
    est = np.full_like(T, 0.5)
    est[-1] = 0.6  # outside at the end
    assert settle_time(T, est, 0.5) is None
    assert settle_time(T, np.ones_like(T), 0.5) is None


def test_settle_time_band_edge():
    est = np.full_like(T, 0.5 + 0.0499)  # just inside the band
    assert settle_time(T, est, 0.5) == 0.0
    est[3000] = 0.5 + 0.0501
    assert settle_time(T, est, 0.5) == pytest.approx(T[3001])


def test_rms_is_time_weighted_on_a_non_uniform_grid():
    # 1 for the first second (densely sampled), 0 for nine seconds (sparsely sampled)
    t = np.concatenate([np.linspace(0.0, 1.0, 1001), np.arange(2.0, 11.0)])
    x = np.where(t <= 1.0, 1.0, 0.0)
    # integral of x^2: 1 on [0, 1] plus the linear fall on [1, 2] (0.5), over 10 s
    assert rms(t, x) == pytest.approx(math.sqrt(0.15), rel=1e-12)
    assert float(np.sqrt(np.mean(x**2))) > 0.99  # what a plain mean would claim


def test_rms_of_a_sine_and_grid_independence():
    for n in (601, 6001, 60001):
        t = np.linspace(0.0, 6.0, n)
        assert rms(t, np.sin(2 * math.pi * t)) == pytest.approx(1 / math.sqrt(2), rel=1e-5)
    t = np.sort(np.concatenate([T, np.linspace(1.0, 1.5, 5000)]))  # refined around a bump
    x = np.exp(-((t - 1.25) / 0.1) ** 2)
    assert rms(t, x) == pytest.approx(rms(T, np.exp(-((T - 1.25) / 0.1) ** 2)), rel=1e-5)


def test_time_mean_degenerate_grids():
    assert time_mean([1.0], [3.0]) == 3.0
    assert math.isnan(time_mean([], []))


def test_signal_metrics_signs_and_keys():
    zs = -0.02 * np.sin(math.pi * T / 6)  # negative excursion: peaks are magnitudes
    m = signal_metrics(T, zs, zs, zs, zs, zs, alpha_hat=np.full_like(T, 0.5), alpha=0.5)
    assert m["peak_zs"] == pytest.approx(0.02, rel=1e-6)
    assert m["alpha_hat_final"] == 0.5 and m["alpha_hat_settle_time"] == 0.0
    assert set(m) == {"peak_zs", "rms_zs", "peak_zus", "peak_zdef", "rms_zs_ddot",
                      "peak_zs_ddot", "rms_F_tire", "wk_rms_zs_ddot", "rms_tyre_load",
                      "travel_used", "alpha_hat_final", "alpha_hat_settle_time"}
