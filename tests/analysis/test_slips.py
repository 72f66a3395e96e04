"""Slip detection and statistics on synthetic series with known events, and on short PDE
runs that chatter at V_tr or slide with oscillations."""

import math

import numpy as np
import pytest

from stickslip.analysis.detection import (
    force_drop_intervals,
    hysteresis_intervals,
    merge_close,
    smooth,
    time_below,
)
from stickslip.analysis.slips import (
    MERGE_GAP_PERIODS,
    default_merge_gap,
    detect_slips,
    slip_statistics,
    velocity_fluctuation,
)
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import run_pde
from stickslip.continuum.plate import SLIP
from stickslip.continuum.sliding import steady_sliding
from stickslip.continuum.stepping import StepControl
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


def test_force_drop_and_velocity_detectors_find_the_same_slips(rng):
    run = _sawtooth(rng, noise=0.02)
    by_velocity = detect_slips(run, v_on=0.02, v_off=0.005)
    by_force = detect_slips(run, method="force", force_drop=0.5, smooth_window=0.5)
    assert len(by_velocity) == len(by_force) == 6
    # the 0.5-wide running mean rounds the force's peak and moves it up to 0.25 earlier
    np.testing.assert_allclose([e.onset for e in by_force], np.arange(6) * 60 + 55, atol=0.3)
    # the last fall runs into the end of the series; the others drop by 1.5, read off the
    # raw force at two samples (noise 0.02 each) at times the smoothing moves by <= 0.25
    # (slope 0.3 while falling): within 3 sqrt(2) 0.02 + 0.25 * 0.3 = 0.16
    assert not by_force[-1].complete
    np.testing.assert_allclose([e.force_drop for e in by_force[:-1]], 1.5, atol=0.16)
    np.testing.assert_allclose([e.recurrence for e in by_velocity[1:]], 60.0, atol=0.05)
    assert force_drop_intervals(run.series.t, np.zeros(10), drop=1.0) == []


def _precursor_run(y: np.ndarray, bin_width: float | None):
    """Two slips whose near-surface rho (the top d_p) starts to fall 6 units before each
    onset, on rows at depths -y."""
    from stickslip.core.runformat import Profiles

    t = np.linspace(0, 200, 20001)
    V = _pulses(t, [50.0, 150.0], 8.0)
    height = 30.0 + 0.02 * np.where(V > 0, V / 0.1, 0.0)  # the plate rises 0.02 in a slip
    pt = np.arange(0, 200, 0.5)
    rho = np.ones((pt.size, y.size))
    near = -y <= 1.0
    for t0 in (50.0, 150.0):
        falling = (pt > t0 - 6.0) & (pt < t0 + 8.0)
        rho[np.ix_(falling, near)] = 1.0 - 0.01 * (pt[falling, None] - (t0 - 6.0))
    profiles = Profiles(y=y, t=pt, rho=rho, v=np.zeros_like(rho))
    run = _run(t, V, extra={"plate_height": height}, profiles=profiles)
    if bin_width is not None:
        run.parameters["bin_width"] = bin_width
    return run


@pytest.mark.parametrize(
    "y, bin_width",
    [(-np.arange(3.0) - 0.5, 1.0), (-np.arange(0.0, 3.0, 0.1), None)],
    ids=["md-bins", "continuum-grid"],
)
def test_dilation_and_precursor_lead_time(y, bin_width):
    run = _precursor_run(y, bin_width)
    events = detect_slips(run, precursor_drop=0.02)
    # from the height at onset (V = V_tr, already 1 % of the way up) to the top
    np.testing.assert_allclose([e.dilation for e in events], 0.02 * 0.99, rtol=1e-3)
    lag = 8.0 / np.pi * np.arcsin(0.01)
    np.testing.assert_allclose([e.precursor_lead for e in events], 4.0 + lag, atol=0.5)
    stats = slip_statistics(run, skip=0, precursor_drop=0.02)
    assert stats["dilation_mean"] == pytest.approx(0.0198, rel=1e-3)
    assert stats["precursor_lead_sem"] < 0.5


def test_surface_rho_is_the_top_bins_mean_on_either_kind_of_profile():
    """A profile linear in depth, rho = 1 - 0.1 |y|: its top d_p averages 0.95 whether it is
    stored as the MD's depth bins (the top bin's mean) or as a continuum grid (trapezoid);
    a fine grid's top row alone (0.99 at y = -0.1 ... ) would say otherwise."""
    from stickslip.analysis.slips import surface_rho
    from stickslip.core.runformat import Profiles

    t = np.zeros(1)
    for y, width in ((-np.arange(4.0) - 0.5, 1.0), (-np.arange(0.0, 4.0, 0.05), None)):
        rho = (1.0 - 0.1 * np.abs(y))[None, :]
        run = _run(t, t, profiles=Profiles(y=y, t=t, rho=rho, v=np.zeros_like(rho)))
        if width is not None:
            run.parameters["bin_width"] = width
        assert surface_rho(run)[0] == pytest.approx(0.95, abs=1e-9)


# --- chatter at V_tr: the merge rule -------------------------------------------------------


def _chattering_pulses(t, onsets, duration, gaps, peak=0.1):
    """Half-sine pulses, each preceded by short blips above V_tr: V rises to 1.01 V_tr for
    0.01 and falls back to 0.99 V_tr for each gap in ``gaps``, then the pulse."""
    V = _pulses(t, onsets, duration, peak)
    for t0 in onsets:
        start = t0 - sum(gaps) - 0.01 * len(gaps)
        for gap in gaps:
            V[(t >= start) & (t < start + 0.01)] = 1.01e-3
            V[(t >= start + 0.01) & (t < start + 0.01 + gap)] = 0.99e-3
            start += 0.01 + gap
    return V


def test_chatter_closer_than_the_merge_gap_is_one_event():
    t = np.linspace(0, 400, 400001)
    onsets = [100.0, 300.0]
    V = _chattering_pulses(t, onsets, 8.0, gaps=(0.02, 0.05, 0.1))
    run = _run(t, V)
    # the default: 1 % of the spring period 2 pi sqrt(m/kappa) = 0.171 for m = 20, kappa = 2.7
    assert default_merge_gap(run) == pytest.approx(MERGE_GAP_PERIODS * 2 * np.pi * (M / 2.7) ** 0.5)
    events = detect_slips(run)
    assert len(events) == 2
    # each starts at its first blip, and ends with its pulse
    lag = 8.0 / np.pi * np.arcsin(0.01)
    np.testing.assert_allclose([e.onset for e in events], np.subtract(onsets, 0.2), atol=1e-3)
    np.testing.assert_allclose([e.end for e in events], np.add(onsets, 8.0 - lag), atol=1e-3)
    np.testing.assert_allclose([e.v_max for e in events], 0.1, rtol=1e-6)
    assert len(detect_slips(run, merge_gap=0.0)) == 8  # each blip its own event
    assert len(detect_slips(run, merge_gap=0.06)) == 4  # the blip 0.1 before each pulse left
    stats = slip_statistics(run, skip=0)
    assert stats["regime"] == "stick-slip" and stats["period_mean"] == pytest.approx(200.0)
    # the minimum duration applies to the joined events: the blips alone would all go
    assert len(detect_slips(run, min_duration=1.0)) == 2
    assert len(detect_slips(run, min_duration=1.0, merge_gap=0.0)) == 2


def test_merge_close_joins_where_the_rest_is_short():
    intervals = [(0, 5), (8, 10), (20, 30), (40, None)]
    onsets, ends = [0.0, 0.8, 2.0, 4.0], [0.4, 1.0, 3.0, math.nan]
    joined = merge_close(intervals, onsets, ends, [0.4, 1.0, 1.0], gap=0.5)
    assert joined == [(0, 10, 0.0, 1.0), (20, 30, 2.0, 3.0), (40, None, 4.0, math.nan)]
    joined = merge_close(intervals, onsets, ends, [0.4, 1.0, 1.0], gap=1.1)
    assert len(joined) == 1 and joined[0][:3] == (0, None, 0.0) and math.isnan(joined[0][3])
    # a long gap without rest (the plate moving back all the while) joins too
    joined = merge_close(intervals, onsets, ends, [0.4, 0.0, 1.0], gap=0.5)
    assert joined == [(0, 30, 0.0, 3.0), (40, None, 4.0, math.nan)]
    assert merge_close(intervals[:2], onsets[:2], ends[:2], [0.4], gap=0.0) == [
        (0, 5, 0.0, 0.4),
        (8, 10, 0.8, 1.0),
    ]
    assert merge_close([], [], [], [], gap=1.0) == []
    with pytest.raises(ValueError, match="rest times"):
        merge_close(intervals, onsets, ends, [0.4], gap=1.0)


def test_time_below_interpolates_between_samples():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([0.0, 2.0, 2.0, 0.0])
    assert time_below(t, y, 1.0, 0.0, 3.0) == pytest.approx(1.0)  # 0..0.5 and 2.5..3
    assert time_below(t, y, 1.0, 0.25, 2.75) == pytest.approx(0.5)
    assert time_below(t, y, 3.0, 0.0, 3.0) == pytest.approx(3.0)
    assert time_below(t, y, 0.0, 0.0, 3.0) == 0.0
    assert time_below(t, y, 1.0, 1.0, 1.0) == 0.0


def test_a_plate_swinging_back_between_forward_swings_never_rests():
    """V0 (1 - 3 cos(omega t)) from t = 10 on, omega the spring's: the plate swings back for
    a third of each period, at rest (|V| < V_tr) only for ~0.07 around its turning points,
    less than the merge gap of 0.171: a slide, not stick-slip."""
    t = np.linspace(0, 400, 400001)
    V0, omega = 0.05, (2.7 / M) ** 0.5
    V = np.where(t > 10, V0 * (1 - 3.0 * np.cos(omega * (t - 10))), 0.0)
    run = _run(t, V, V0=V0)
    assert len(hysteresis_intervals(t, V, 1e-3)) == 23  # each forward swing
    events = detect_slips(run)
    assert len(events) == 1 and not events[0].complete
    onset = 10 + np.arccos((1 - 1e-3 / V0) / 3) / omega
    assert events[0].onset == pytest.approx(onset, abs=1e-3)
    stats = slip_statistics(run)
    assert stats["regime"] == "oscillating sliding" and stats["window"] == [200.0, 400.0]
    swing = 3.0 * (np.sin(omega * 390.0) - np.sin(omega * 190.0)) / (omega * 200.0)
    assert stats["v_mean"] == pytest.approx(V0 * (1 - swing), rel=1e-4)
    assert slip_statistics(run, merge_gap=0.0)["regime"] == "stick-slip"


def test_bad_merge_gap_and_oscillation_threshold_are_refused():
    t = np.linspace(0, 1, 11)
    run = _run(t, t)
    with pytest.raises(ParameterError, match=r"^merge_gap = -1\.0 is outside the valid range"):
        detect_slips(run, merge_gap=-1.0)
    with pytest.raises(ParameterError, match=r"^oscillation_threshold = 0\.0 .*\(0, inf\)$"):
        slip_statistics(run, oscillation_threshold=0.0)
    with pytest.raises(ParameterError, match="oscillation_threshold = nan"):
        slip_statistics(run, oscillation_threshold=math.nan)


# --- sliding with oscillations -------------------------------------------------------------


def test_oscillating_sliding_is_told_from_steady_sliding():
    t = np.linspace(0, 400, 40001)
    V0 = 0.05
    for amplitude, regime in ((0.9, "oscillating sliding"), (0.05, "sliding")):
        # onset at t = 10, then V0 (1 - amplitude cos(omega t)): never back below V_tr
        V = np.where(t > 10, V0 * (1 - amplitude * np.cos(2 * np.pi * (t - 10) / 40.0)), 0.0)
        stats = slip_statistics(_run(t, V, V0=V0))
        assert stats["regime"] == regime
        # RMS of a cosine over whole periods: amplitude / sqrt(2)
        assert stats["v_fluctuation"] == pytest.approx(amplitude / 2**0.5, rel=1e-3)
        assert stats["v_mean"] == pytest.approx(V0, rel=1e-3)
        assert stats["n_slips_total"] == 1 and stats["n_slips"] == 0
    # undefined without motion, or without two samples in the window
    assert math.isnan(velocity_fluctuation(t, np.zeros_like(t), 0.0, 400.0))
    assert math.isnan(velocity_fluctuation(t, V, 100.0, 100.005))
    # the threshold is a parameter: amplitude 0.05 (fluctuation 0.035) above a threshold of 0.01
    stats = slip_statistics(_run(t, V, V0=V0), oscillation_threshold=0.01)
    assert stats["regime"] == "oscillating sliding"


def test_sliding_window_starts_at_the_onset():
    """A slide that starts in the run's second half is averaged from its onset on, so the
    stick before it is neither in v_mean nor in the fluctuation."""
    t = np.linspace(0, 100, 10001)
    V = np.where(t > 70, 0.2, 0.0)
    stats = slip_statistics(_run(t, V))
    assert stats["regime"] == "sliding" and stats["v_mean"] == pytest.approx(0.2, rel=1e-3)
    assert stats["window"][0] == pytest.approx(70.0, abs=0.01)


# --- the behaviours in short PDE runs ------------------------------------------------------

DY = 0.2
CREEPING = dict(V0=0.05, kappa=0.5, eps=0.5)  # the issue's plate and layer, noise rate 1e-2


def _preloaded_pde(m, Delta, t_end, seed, **physics):
    p = ContinuumParameters(m=m, **physics)
    n = int(round(p.Ly / DY)) + 1
    initial = {"rho": np.ones(n), "Delta": Delta, "V": 0.0}
    return run_pde(p, Noise(rate=1e-2), t_end=t_end, dy=DY, initial=initial, seed=seed)


def _switch_times(run):
    phase = run.series.extra["phase"]
    return run.series.t[np.flatnonzero(phase[1:] != phase[:-1])]


def test_pde_chatter_at_a_slow_onset_is_one_slip():
    """The issue's plate (m = 100, kappa = 0.5) and layer (eps = 0.5, noise rate 1e-2),
    preloaded just below onset: the plate creeps at V close to V_tr and the noise carries it
    across five times within 0.002 (seed 11; 2 of the first 16 seeds chatter here). The
    analysis gives one slip, from the first crossing on."""
    run = _preloaded_pde(100.0, 52.3, 14.0, seed=11, **CREEPING)
    switches = _switch_times(run)
    assert len(switches) == 5 and switches[-1] - switches[0] < 0.002
    assert run.series.extra["phase"][-1] == SLIP
    assert len(detect_slips(run, merge_gap=0.0)) == 3  # read as three slips, two complete
    events = detect_slips(run)
    assert len(events) == 1 and not events[0].complete
    assert events[0].onset == pytest.approx(switches[0], abs=1e-4)
    stats = slip_statistics(run)
    assert stats["regime"] in ("sliding", "oscillating sliding") and stats["n_slips"] == 0
    assert slip_statistics(run, merge_gap=0.0)["regime"] == "stick-slip"  # as it was


def test_pde_oscillating_sliding():
    """m = 100 (the issue's plate) on a stiffer spring, kappa = 2.7, with the issue's layer:
    the plate slides from t = 3.9 on and never re-sticks, V swinging between ~0.0014 and
    0.18 with a period of ~60 (the steady slide at V0 is unstable; the noise keeps the layer
    fluid through the slow part of each swing). rtol 1e-4 keeps the run at ~2 s."""
    p = ContinuumParameters(m=100.0, **{**CREEPING, "kappa": 2.7})
    n = int(round(p.Ly / DY)) + 1
    initial = {"rho": np.ones(n), "Delta": 10.5, "V": 0.0}
    control = StepControl(rtol=1e-4, h_max=0.3)
    run = run_pde(p, Noise(rate=1e-2), t_end=100.0, dy=DY, initial=initial, control=control)
    t, V = run.series.t, run.series.V
    assert len(_switch_times(run)) == 1 and run.series.extra["phase"][-1] == SLIP
    assert V[t > 40].min() > p.V_tr and V[t > 40].max() > 2 * p.V0
    stats = slip_statistics(run)
    assert stats["regime"] == "oscillating sliding" and stats["n_slips_total"] == 1
    assert stats["v_fluctuation"] > 0.5
    # from the steady state at V0 = 0.5 (linearly stable) the paper's layer slides steadily
    p = ContinuumParameters(V0=0.5)
    state = steady_sliding(p, dy=DY)
    initial = {"rho": state.rho, "Delta": -state.sigma / p.kappa, "V": p.V0}
    steady = run_pde(p, Noise.paper(), t_end=60.0, dy=DY, initial=initial)
    stats = slip_statistics(steady)
    assert stats["regime"] == "sliding" and stats["v_fluctuation"] < 1e-4


@pytest.mark.slow
def test_pde_issue_run_is_oscillating_sliding():
    """The issue's run (~35 s): from rest, chatter at the first onset (t = 1053.17), then
    sliding to the end with V between ~0.002 and 0.18 about V0. stickslip analyze called it
    stick-slip with period 0.0127 and v_max 0.001."""
    p = ContinuumParameters(m=100.0, **CREEPING)
    run = run_pde(p, Noise(rate=1e-2), t_end=3000.0)
    switches = _switch_times(run)
    assert len(switches) >= 3 and switches[-1] - switches[0] < 0.1
    stats = slip_statistics(run)
    assert stats["regime"] == "oscillating sliding" and stats["n_slips_total"] == 1
    assert stats["v_mean"] == pytest.approx(p.V0, rel=0.05)
    assert stats["v_fluctuation"] > 0.5
