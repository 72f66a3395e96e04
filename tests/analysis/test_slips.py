"""Slip detection and statistics on synthetic series with known events."""

import math

import numpy as np
import pytest

from stickslip.analysis.detection import force_drop_intervals, hysteresis_intervals, smooth
from stickslip.analysis.slips import detect_slips, slip_statistics
from stickslip.core.runformat import Run, Series
from stickslip.core.validation import ParameterError

M = 20.0


def _run(t, V, sigma=None, Delta=None, V0=0.01, V_tr=1e-3, extra=None, profiles=None):
    sigma = -np.ones_like(t) if sigma is None else sigma
    Delta = np.ones_like(t) if Delta is None else Delta
    series = Series(
        t=t, x=V0 * t - Delta, V=V, sigma=sigma, F=2.7 * Delta, Delta=Delta, extra=extra or {}
    )
    return Run(
        model="pde",
        parameters={"m": M, "V0": V0, "V_tr": V_tr, "kappa": 2.7},
        series=series,
        profiles=profiles,
    )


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
    naive = hysteresis_intervals(t, V, on=1e-3)
    assert len(naive) > 100  # the noise alone crosses the threshold
    robust = hysteresis_intervals(t, V, on=0.02, off=0.005, min_duration=1.0)
    assert len(robust) == 3
    # smoothing first does it without hysteresis
    assert len(hysteresis_intervals(t, smooth(t, V, 1.0), on=0.01)) == 3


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
    run = _run(t, t)
    with pytest.raises(ParameterError, match="v_off"):
        detect_slips(run, v_on=1e-3, v_off=1e-2)
    with pytest.raises(ParameterError, match="v_on"):
        detect_slips(run, v_on=-1.0)
    with pytest.raises(ParameterError, match="method"):
        detect_slips(run, method="seismic")


def _sawtooth(rng, noise=0.0):
    """Spring loading at rate 0.027, dropping by 1.5 in a 5-unit slip every 60 units."""
    t = np.linspace(0, 360, 36001)
    phase = np.mod(t, 60.0)
    slipping = phase >= 55.0
    F = 5.0 + 0.027 * np.where(slipping, 55.0, phase) - np.where(slipping, (phase - 55.0) * 0.3, 0)
    V = np.where(slipping, 0.1 * np.sin(np.pi * (phase - 55.0) / 5.0), 0.0)
    F = F + rng.normal(0, noise, t.size)
    V = V + rng.normal(0, noise * 0.01, t.size)
    Delta = F / 2.7
    return _run(t, V, sigma=-F, Delta=Delta)


def test_force_drop_and_kinetic_detectors_find_the_same_slips(rng):
    run = _sawtooth(rng, noise=0.02)
    by_velocity = detect_slips(run, v_on=0.02, v_off=0.005)
    by_force = detect_slips(run, method="force", force_drop=0.5, smooth_window=0.5)
    by_energy = detect_slips(run, method="kinetic", v_on=0.02, v_off=0.005)
    assert len(by_velocity) == len(by_force) == len(by_energy) == 6
    # the 0.5-wide running mean rounds the force's peak and moves it up to 0.25 earlier
    np.testing.assert_allclose([e.onset for e in by_force], np.arange(6) * 60 + 55, atol=0.3)
    # the last fall runs into the end of the series; the others drop by 1.5, read off the
    # raw force at two samples (noise 0.02 each) at times the smoothing moves by <= 0.25
    # (slope 0.3 while falling): within 3 sqrt(2) 0.02 + 0.25 * 0.3 = 0.16
    assert not by_force[-1].complete
    np.testing.assert_allclose([e.force_drop for e in by_force[:-1]], 1.5, atol=0.16)
    np.testing.assert_allclose([e.recurrence for e in by_velocity[1:]], 60.0, atol=0.05)
    # a grains' kinetic energy series, when present, is what "kinetic" uses
    burst = 0.5 * M * np.where(run.series.V > 0.05, 1.0, 0.0)
    run.series.extra["kinetic_energy"] = burst
    assert len(detect_slips(run, method="kinetic", v_on=0.2)) == 6
    assert force_drop_intervals(run.series.t, np.zeros(10), drop=1.0) == []


def test_dilation_and_precursor_lead_time():
    from stickslip.core.runformat import Profiles

    t = np.linspace(0, 200, 20001)
    V = _pulses(t, [50.0, 150.0], 8.0)
    height = 30.0 + 0.02 * np.where(V > 0, V / 0.1, 0.0)  # the plate rises 0.02 in a slip
    pt = np.arange(0, 200, 0.5)
    rho = np.ones((pt.size, 3))
    for t0 in (50.0, 150.0):  # rho at the plate starts to fall 6 units before each onset
        falling = (pt > t0 - 6.0) & (pt < t0 + 8.0)
        rho[falling, 0] = 1.0 - 0.01 * (pt[falling] - (t0 - 6.0))
    profiles = Profiles(y=-np.arange(3.0), t=pt, rho=rho, v=np.zeros_like(rho))
    run = _run(t, V, extra={"plate_height": height}, profiles=profiles)
    events = detect_slips(run, precursor_drop=0.02)
    # from the height at onset (V = V_tr, already 1 % of the way up) to the top
    np.testing.assert_allclose([e.dilation for e in events], 0.02 * 0.99, rtol=1e-3)
    lag = 8.0 / np.pi * np.arcsin(0.01)
    np.testing.assert_allclose([e.precursor_lead for e in events], 4.0 + lag, atol=0.5)
    stats = slip_statistics(run, skip=0, precursor_drop=0.02)
    assert stats["dilation_mean"] == pytest.approx(0.0198, rel=1e-3)
    assert stats["precursor_lead_sem"] < 0.5
