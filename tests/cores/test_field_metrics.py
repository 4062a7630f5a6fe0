"""The field's metrics: ISO 2631-1 W_k weighting against the standard's table, tyre load,
travel used."""

from __future__ import annotations

import numpy as np
import pytest

from fmus import metrics
from fmus.core.model import TABLE1

# ISO 2631-1:1997 Table 3, principal weighting W_k: the weighting factor x 1000 at the
# nominal one-third-octave band centre frequencies [Hz].
WK_TABLE = {0.5: 418, 0.63: 459, 0.8: 477, 1.0: 482, 1.25: 484, 1.6: 494, 2.0: 531,
            2.5: 631, 3.15: 804, 4.0: 967, 5.0: 1039, 6.3: 1054, 8.0: 1036, 10.0: 988,
            12.5: 902, 16.0: 768, 20.0: 636, 25.0: 513, 31.5: 405, 40.0: 314, 50.0: 246,
            63.0: 186, 80.0: 132}
F = np.array(list(WK_TABLE))
GAIN = np.array(list(WK_TABLE.values())) / 1000.0


def _db(a, b):
    return 20.0 * np.log10(np.asarray(a) / np.asarray(b))


def test_parameters_are_the_standards():
    """ISO 2631-1 Table A.2 (ISO 8041 Table B.1), W_k row."""
    w = metrics.WK
    assert (w.f1, w.f2, w.f3, w.f4, w.q4) == (0.4, 100.0, 12.5, 12.5, 0.63)
    assert (w.f5, w.q5, w.f6, w.q6, w.k) == (2.37, 0.91, 3.35, 0.91, 1.0)


def test_analog_weighting_is_the_table():
    """The transfer function reproduces the table to its three significant digits."""
    assert np.max(np.abs(_db(metrics.analog_weighting(F), GAIN))) < 0.05


@pytest.mark.parametrize("fs", [1000.0, 2000.0, 4000.0])
def test_digital_weighting_within_half_a_db_of_the_table(fs):
    """0.5 to 80 Hz within 0.5 dB of Table 3 at the master's recording rates (1 ms and
    shorter steps)."""
    assert np.max(np.abs(_db(metrics.digital_weighting(F, fs), GAIN))) < 0.5


@pytest.mark.parametrize("f", [0.5, 1.0, 4.0, 6.3, 12.5, 31.5, 80.0])
def test_sine_through_the_filter_is_weighted_like_the_table(f):
    """The filter as run on a record at 1 kHz: a unit sine, 15 s to settle (the 0.4 Hz
    high-pass), then 10 s (whole periods of every frequency here): RMS * sqrt 2 is the
    table's factor within 0.5 dB."""
    fs = 1000.0
    t = np.arange(25000) / fs
    y = metrics.weighted(np.sin(2 * np.pi * f * t), fs)
    tail = y[15000:]
    gain = np.sqrt(2.0 * np.mean(tail * tail))
    assert abs(_db(gain, WK_TABLE[f] / 1000.0)) < 0.5


def test_weighting_needs_a_sampling_rate_that_holds_it():
    with pytest.raises(ValueError, match="fs"):
        metrics.digital_sections(0.0)
    with pytest.raises(ValueError, match="must be above"):
        metrics.digital_sections(20.0)  # the transition at 12.5 Hz is above 0.45 fs
    # 100 Hz records (the rough run's): the band-limiting low-pass is left out
    assert len(metrics.digital_sections(100.0)) == 3
    assert len(metrics.digital_sections(1000.0)) == 4


def test_wk_rms_of_a_sine_and_of_an_uneven_grid():
    """a_w of a 4 Hz sine of amplitude 2 m/s2 is 2 W_k(4) / sqrt 2 (after the transient:
    the whole-run value includes it, so compare the settled part); an uneven grid is
    resampled and gives the same figure."""
    t = np.arange(0, 30.0, 1e-3)
    a = 2.0 * np.sin(2 * np.pi * 4.0 * t)
    full = metrics.wk_rms(t, a)
    expected = 2.0 * 0.967 / np.sqrt(2.0)
    assert abs(_db(full, expected)) < 0.5
    rng = np.random.default_rng(3)
    tu = np.sort(np.concatenate([t[::2], rng.uniform(0, t[-1], 2000)]))
    uneven = metrics.wk_rms(tu, 2.0 * np.sin(2 * np.pi * 4.0 * tu))
    assert abs(uneven / full - 1.0) < 0.01
    assert metrics.wk_rms(t[:2], a[:2]) is None


def test_tyre_load_and_travel():
    t = np.linspace(0.0, 2.0, 2001)
    F = 500.0 * np.sin(2 * np.pi * 3.0 * t)
    zdef = 0.02 * np.sin(2 * np.pi * 1.0 * t)
    m = metrics.field_metrics(t, np.zeros_like(t), F, zdef)
    static = (TABLE1.ms + TABLE1.mus) * metrics.GRAVITY
    assert m["rms_tyre_load"] == pytest.approx(500.0 / np.sqrt(2) / static, rel=1e-3)
    assert m["travel_used"] == pytest.approx(0.02 / metrics.TRAVEL_LIMIT, rel=1e-6)
    m2 = metrics.field_metrics(t, np.zeros_like(t), F, zdef, static_load=1000.0,
                               travel_limit=0.04)
    assert m2["rms_tyre_load"] == pytest.approx(500.0 / np.sqrt(2) / 1000.0, rel=1e-3)
    assert m2["travel_used"] == pytest.approx(0.5, rel=1e-6)
    with pytest.raises(ValueError, match="travel_limit"):
        metrics.field_metrics(t, t, F, zdef, travel_limit=0.0)


def test_signal_metrics_report_the_field_figures():
    t = np.linspace(0.0, 2.0, 2001)
    x = np.sin(2 * np.pi * 2.0 * t)
    m = metrics.signal_metrics(t, x, x, 0.01 * x, x, 100 * x)
    for key in ("wk_rms_zs_ddot", "rms_tyre_load", "travel_used"):
        assert key in m and m[key] > 0
    assert {c.key for c in metrics.COLUMNS} >= {"wk_rms_zs_ddot", "rms_tyre_load",
                                                 "travel_used"}


def test_a_record_too_coarse_for_the_weighting_has_no_comfort_figure():
    """A variable-step run recorded at 64 ms (15.6 Hz) cannot hold the 4-8 Hz band: None,
    and the run's other metrics are computed."""
    t = np.arange(0.0, 6.0, 0.064)
    x = np.sin(2 * np.pi * 1.0 * t)
    assert metrics.wk_rms(t, x) is None
    m = metrics.field_metrics(t, x, 100.0 * x, 0.01 * x)
    assert m["wk_rms_zs_ddot"] is None and m["rms_tyre_load"] > 0 and m["travel_used"] > 0
