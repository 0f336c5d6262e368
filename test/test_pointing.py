"""Line-of-sight spectra and step figures against closed forms (issue 15)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from irst_ros.analysis.report import step_metrics, targets_of
from irst_ros.core.control import Gains
from irst_ros.core.metrics import URAD, los_spectrum


def test_the_cumulative_rms_ends_at_the_rms_and_rises_at_each_tone():
    fs, n = 1000.0, 40_000
    t = np.arange(n) / fs
    # 30 urad at 2 Hz and 40 urad at 60 Hz: 50 urad peak-RMS-sum, 35.36 urad RMS.
    e = 30 * URAD * np.sin(2 * np.pi * 2.0 * t) + 40 * URAD * np.sin(2 * np.pi * 60.0 * t)
    f, psd, cum = los_spectrum(t, e)
    assert cum[-1] == pytest.approx(np.sqrt(np.mean(e ** 2)), rel=0.01)
    assert cum[-1] / URAD == pytest.approx(math.sqrt(30 ** 2 + 40 ** 2) / math.sqrt(2), rel=0.01)
    below = cum[(f > 5) & (f < 50)]
    assert np.allclose(below / URAD, 30 / math.sqrt(2), rtol=0.02)   # only the 2 Hz tone
    assert f[np.argmax(psd)] == pytest.approx(60.0, abs=0.3)


def test_step_figures_of_a_second_order_response():
    """y = 1 - e^(-z w t) (cos(wd t) + z/sqrt(1-z^2) sin(wd t)): overshoot
    exp(-pi z / sqrt(1 - z^2)); settling (2 %) where |y - 1| last leaves 0.02."""
    z, w = 0.3, 10.0
    t = np.arange(0, 6, 1e-4)
    wd = w * math.sqrt(1 - z * z)
    y = 1 - np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    rec = {'t': t, 'x': np.column_stack([np.zeros_like(t), 0.01 * y, np.zeros((t.size, 4))])}
    steps = step_metrics(rec, {'pitch': (1, 0.01)})['pitch']
    overshoot = 100 * math.exp(-math.pi * z / math.sqrt(1 - z * z))
    assert steps['overshoot_pct'] == pytest.approx(overshoot, rel=1e-3)
    assert steps['settling_time_s'] == pytest.approx(t[np.abs(y - 1) > 0.02][-1], abs=2e-4)
    assert steps['steady_state_error'] == pytest.approx(0.0, abs=1e-6)
    # A response that never reaches 90 % has no rise or settling time.
    slow = {'t': t, 'x': np.column_stack([np.zeros_like(t), 0.005 * y, np.zeros((t.size, 4))])}
    assert math.isnan(step_metrics(slow, {'pitch': (1, 0.01)})['pitch']['rise_time_s'])


def test_the_steps_a_scenario_takes_are_its_setpoints_away_from_the_initial_state():
    laws = [Gains.rate_pi(kp=10.0, rate_setpoint=6.0), Gains.position_pd(kp=20.0, kd=6.0,
                                                                          setpoint=0.01),
            Gains.position_pd(kp=8.0, kd=1.0)]
    setpoints, steps = targets_of(laws, [0.0, 0.0, 0.0], [6.0, 0.0, 0.0])
    assert setpoints == {'pitch': 0.01, 'roll': 0.0}
    assert steps == {'pitch': (1, 0.01)}


def test_log_axes_over_three_decades_get_thin_minor_ticks_and_narrow_ones_keep_theirs(tmp_path):
    """irst_ros.analysis.figures.save: the thinning that halves a Bode figure's drawing
    must not take a narrow log axis' labelled minor ticks (2, 3, 4 x 10^k) away."""
    from matplotlib.ticker import LogLocator

    from irst_ros.analysis.figures import LOG_MINOR_SUBS, save, use_agg
    plt = use_agg()
    fig, (wide, narrow) = plt.subplots(2, 1, figsize=(8, 6))   # room for every decade
    f = np.logspace(-2, 3, 50)
    wide.loglog(f, 1.0 / f)
    narrow.semilogy(f, 0.2 + 0.2 * np.exp(-f))          # 0.2 to 0.4: under a decade
    minor_before = narrow.yaxis.get_minor_locator()
    save(fig, tmp_path / 'f.png')
    for axis in (wide.xaxis, wide.yaxis):
        assert isinstance(axis.get_minor_locator(), LogLocator)
        ticks = axis.get_minorticklocs()
        assert sorted(t for t in ticks if 1.0 < t < 10.0) == list(LOG_MINOR_SUBS)
    assert narrow.yaxis.get_minor_locator() is minor_before
    assert (tmp_path / 'f.png').stat().st_size > 1000
