"""Pairs of next slips from shared states (analysis/branched.py) on synthetic series with
known slips: a slip under way at the branch point is not the next one, a side without a
complete slip leaves no pair, and two branch points in one stick pair the reference's slip
once."""

import numpy as np
import pytest

from stickslip.analysis.branched import first_slip_after, pairs
from stickslip.core.runformat import Run, Series

M = 20.0


def lag(duration=8.0, peak=0.1):
    """From a pulse's start to its crossing of V_tr = 0.02."""
    return duration / np.pi * np.arcsin(0.02 / peak)


def _run(onsets, duration=8.0, t_end=100.0, peak=0.1):
    """A run with half-sine slips at ``onsets`` (t from 0), the deflection falling by 1 in each."""
    t = np.linspace(0.0, t_end, int(t_end * 100) + 1)
    V = np.zeros_like(t)
    Delta = 2.0 + 0.01 * t
    for t0 in onsets:
        inside = (t >= t0) & (t <= t0 + duration)
        V[inside] = peak * np.sin(np.pi * (t[inside] - t0) / duration)
        Delta = Delta - np.clip((t - t0) / duration, 0.0, 1.0)
    series = Series(t=t, x=0.01 * t - Delta, V=V, sigma=-2.7 * Delta, F=2.7 * Delta, Delta=Delta)
    parameters = {"m": M, "V0": 0.01, "kappa": 2.7, "V_tr": 0.02, "V_tr_off": 0.005}
    return Run(model="md", parameters=parameters, series=series)


def test_the_next_slip_is_the_first_complete_one_begun_after_the_point():
    event = first_slip_after(_run([-2.0, 30.0, 70.0]))  # under way at t = 0: skipped
    assert event.onset == pytest.approx(30.0 + lag(), abs=1e-3)
    assert first_slip_after(_run([95.0])) is None  # not over when the run ends
    assert first_slip_after(_run([])) is None


def test_pairs_keep_both_sides_values_and_drop_a_shared_reference_slip():
    spacing = 20.0
    # points at chain times 0, 20, 40: the reference's next slip is at chain time 30 for the
    # first two (one stick), 70 for the third; each branch slips on its own
    points = [
        (_run([30.0]), _run([33.0], duration=9.0)),
        (_run([10.0]), _run([12.0])),  # the same reference slip as point 0: dropped
        (_run([30.0]), None),  # branch not run yet: no pair
        (_run([5.0]), _run([6.0], peak=0.12)),
    ]
    reference, branch, kept = pairs(points, spacing, horizon=100.0)
    assert kept == [0, 3]
    assert [r["wait"] for r in reference] == pytest.approx(np.add([30.0, 5.0], lag()), abs=1e-3)
    waits = [33.0 + lag(9.0), 6.0 + lag(peak=0.12)]
    assert [b["wait"] for b in branch] == pytest.approx(waits, abs=1e-3)
    assert branch[1]["V_m"] == pytest.approx(0.12, rel=1e-3)
    # from the crossing of V_tr = 0.02 up to that of V_tr_off = 0.005 down, loading at 0.01
    inside = 8.0 - lag() - 8.0 / np.pi * np.arcsin(0.005 / 0.1)
    assert reference[0]["deflection_drop"] == pytest.approx(inside / 8.0 - 0.01 * inside, abs=1e-3)
    assert branch[0]["slip_duration"] > reference[0]["slip_duration"]


def test_both_sides_are_read_to_the_same_horizon():
    """A reference slip over after the horizon does not count, as the branch's could not:
    the pair is left out on both sides, never kept with the reference's long slip."""
    long_reference = _run([10.0], duration=40.0)  # over at t = 50
    short_branch = _run([10.0], duration=8.0)
    assert first_slip_after(long_reference, horizon=60.0).end == pytest.approx(49.36, abs=0.01)
    assert first_slip_after(long_reference, horizon=36.0) is None
    reference, branch, kept = pairs([(long_reference, short_branch)], 20.0, horizon=36.0)
    assert kept == [] and reference == [] and branch == []
    assert pairs([(long_reference, short_branch)], 20.0, horizon=60.0)[2] == [0]
