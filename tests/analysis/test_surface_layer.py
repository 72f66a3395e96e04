"""Per-slip extent along the layer and the grains holding the plate, on synthetic runs."""

import numpy as np
import pytest

from stickslip.analysis.slips import SlipEvent, detect_slips
from stickslip.analysis.surface_layer import holding_grains, slip_extent, surface_values
from stickslip.core.runformat import Run, Series, Surface
from stickslip.core.validation import ParameterError

NAN = float("nan")


def event(onset: float, end: float) -> SlipEvent:
    return SlipEvent(onset, end, *([NAN] * 10))


def synthetic_run(moving_bins: int, bins: int = 10, with_surface: bool = True) -> Run:
    """A plate at rest but for one slip in t in [10, 12] peaking at V = 0.2 at t = 11; the
    surface layer's first ``moving_bins`` bins move at 0.8 V, the rest at 0.3 V. Until the
    slip (detected from V > 0.02: t > 10.1) 30 grains touch the plate, 20 stuck;
    participation 12."""
    t = np.arange(0.0, 20.0, 0.01)
    V = np.where(np.abs(t - 11) < 1, 0.2 * (1 - np.abs(t - 11)), 0.0)
    series = Series(t=t, x=np.zeros_like(t), V=V, sigma=-V, F=V, Delta=V)
    ts = np.arange(0.08, 20.0, 0.08)
    Vs = np.interp(ts, t, V)
    vx = np.tile(0.3 * Vs[:, None], (1, bins))
    vx[:, :moving_bins] = 0.8 * Vs[:, None]
    vx[:, -1] = np.nan  # a bin without surface grains
    surface = Surface(
        x=np.arange(bins) + 0.5,
        t=ts,
        vx=vx,
        plate_grains=np.where(ts < 10.1, 30, 25),
        plate_stuck=np.where(ts < 10.1, 20, 3),
        force=np.zeros(ts.size),
        participation=np.where(ts < 10.1, 12.0, 4.0),
        depth=2.0,
    )
    parameters = {"m": 20.0, "kappa": 2.7, "V0": 0.01, "V_tr": 0.02, "V_tr_off": 0.005}
    return Run("md", parameters, series, surface=surface if with_surface else None)


def test_the_extent_is_the_share_of_the_length_moving_with_the_plate_at_its_peak():
    events = [event(10.0, 12.0)]
    assert slip_extent(synthetic_run(3), events) == pytest.approx([3 / 9])
    assert slip_extent(synthetic_run(9), events) == pytest.approx([1.0])
    # at share 0.25 the slower bins move too
    assert slip_extent(synthetic_run(3), events, share=0.25) == pytest.approx([1.0])


def test_the_grains_before_onset_are_those_of_the_stuck_phase():
    held = holding_grains(synthetic_run(3), [event(10.0, 12.0)])
    assert held["plate_grains"] == pytest.approx([30])
    assert held["plate_stuck"] == pytest.approx([20])
    assert held["participation"] == pytest.approx([12.0])


def test_slips_outside_the_surface_rows_are_nan_and_bad_shares_refused():
    run = synthetic_run(3, with_surface=False)
    assert np.isnan(slip_extent(run, [event(10.0, 12.0)])).all()
    assert np.isnan(holding_grains(run, [event(10.0, 12.0)])["plate_stuck"]).all()
    late = [event(25.0, NAN)]  # after the rows end
    assert np.isnan(slip_extent(synthetic_run(3), late)).all()
    with pytest.raises(ParameterError, match="share = 1.5"):
        slip_extent(synthetic_run(3), late, share=1.5)


def test_surface_values_are_those_of_the_complete_slips_after_the_first():
    run = synthetic_run(3)
    values = surface_values(run, skip=0)
    assert values["slip_extent"] == pytest.approx([3 / 9])
    assert values["plate_stuck"] == pytest.approx([20])
    assert values["onset"] == pytest.approx([e.onset for e in detect_slips(run) if e.complete])
    assert surface_values(run, skip=1)["slip_extent"] == []  # its only slip is the first
