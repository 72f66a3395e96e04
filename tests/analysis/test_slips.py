"""Slip detection and statistics on synthetic series with known events."""

import math

import numpy as np
import pytest

from analysis.slips import detect_slips, slip_intervals, slip_statistics
from stickslip.runformat import Run, Series
from stickslip.validation import ParameterError

M = 20.0


def _run(t, V, sigma=None, Delta=None, V0=0.01, V_tr=1e-3):
    sigma = -np.ones_like(t) if sigma is None else sigma
    Delta = np.ones_like(t) if Delta is None else Delta
    series = Series(t=t, x=V0 * t - Delta, V=V, sigma=sigma, F=2.7 * Delta, Delta=Delta)
    return Run(model="pde", parameters={"m": M, "V0": V0, "V_tr": V_tr}, series=series)


def _pulses(t, onsets, duration, peak=0.1):
    """Half-sine velocity pulses: known onsets, ends and peaks."""
    V = np.zeros_like(t)
    for t0 in onsets:
        inside = (t >= t0) & (t <= t0 + duration)
        V[inside] = peak * np.sin(np.pi * (t[inside] - t0) / duration)
    return V


def test_known_events_are_found_with_interpolated_times():
    t = np.linspace(0, 400, 40001)
    onsets = [50.0, 150.0, 250.0, 350.0]
    V = _pulses(t, onsets, 8.0)
    sigma = -(6.0 + 0.001 * t)
    events = detect_slips(_run(t, V, sigma=sigma))
    assert len(events) == 4
    # V crosses 1e-3 at t0 + (8/pi) asin(0.01)
    lag = 8.0 / np.pi * np.arcsin(0.01)
    np.testing.assert_allclose([e.onset for e in events], np.add(onsets, lag), atol=1e-4)
    np.testing.assert_allclose([e.duration for e in events], 8.0 - 2 * lag, atol=1e-4)
    np.testing.assert_allclose([e.v_max for e in events], 0.1, rtol=1e-6)
    np.testing.assert_allclose(
        [e.onset_stress_ratio for e in events], (6.0 + 0.001 * np.add(onsets, lag)) / M, rtol=1e-6
    )
    np.testing.assert_allclose(
        [e.slip_stress_ratio for e in events], (6.0 + 0.001 * (np.add(onsets, 4.0))) / M, rtol=1e-6
    )
    stats = slip_statistics(_run(t, V, sigma=sigma))
    assert stats["regime"] == "stick-slip"
    assert stats["n_slips"] == 3  # the first is left out
    assert stats["period_mean"] == pytest.approx(100.0, abs=1e-6)
    assert stats["period_std"] == pytest.approx(0.0, abs=1e-6)


def test_hysteresis_and_minimum_duration_reject_noise(rng):
    t = np.linspace(0, 400, 40001)
    V = _pulses(t, [50.0, 150.0, 250.0], 8.0) + rng.normal(0, 3e-3, t.size)
    naive = slip_intervals(t, V, v_on=1e-3)
    assert len(naive) > 100  # the noise alone crosses the threshold
    robust = slip_intervals(t, V, v_on=0.02, v_off=0.005, min_duration=1.0)
    assert len(robust) == 3


def test_no_events_is_stuck_and_sliding_is_sliding():
    t = np.linspace(0, 100, 1001)
    assert slip_statistics(_run(t, np.zeros_like(t)))["regime"] == "stuck"
    V = np.where(t > 10, 0.2, 0.0)
    stats = slip_statistics(_run(t, V, sigma=-np.full_like(t, 5.96)))
    assert stats["regime"] == "sliding"
    assert stats["v_mean"] == pytest.approx(0.2)
    assert stats["stress_ratio_mean"] == pytest.approx(5.96 / M)
    assert math.isnan(stats["period_mean"])


def test_bad_thresholds_are_refused():
    t = np.linspace(0, 1, 11)
    with pytest.raises(ParameterError, match="v_off"):
        slip_intervals(t, t, v_on=1e-3, v_off=1e-2)
    with pytest.raises(ParameterError, match="v_on"):
        slip_intervals(t, t, v_on=-1.0)
