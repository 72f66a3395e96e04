"""The noise rate from the slip precursor: the model's curve inverted at the MD's lead."""

import math

import numpy as np
import pytest

from stickslip.campaigns.noise_fit import CurvePoint, precursor_curve, rate_from_precursor
from stickslip.core.validation import ParameterError


def _curve(leads, sd=0.2, rates=None):
    """A curve of known leads at rates 1e-4 ... (half a decade apart)."""
    rates = rates if rates is not None else np.logspace(-4, -4 + 0.5 * (len(leads) - 1), len(leads))
    return [
        CurvePoint(r, lead, sd, 8, 8, 100.0, 0.36, "stick-slip")
        for r, lead in zip(rates, leads, strict=True)
    ]


def test_a_lead_linear_in_log_rate_is_inverted_with_its_interval():
    """lead = 2 + log10(R / 1e-4): an MD lead of 3.5 +- 0.3 (model spread 0.4, combined 0.5)
    is R = 10^-2.5 with the interval 10^-3 ... 10^-2."""
    curve = _curve([2.0 + 0.5 * k for k in range(9)], sd=0.4)
    fit = rate_from_precursor(curve, 3.5, 0.3)
    assert fit.value == pytest.approx(10**-2.5, rel=1e-9)
    assert fit.low == pytest.approx(1e-3, rel=1e-9)
    assert fit.high == pytest.approx(1e-2, rel=1e-9)


def test_a_lead_beyond_the_curve_is_a_one_sided_bound():
    curve = _curve([1.0, 1.2, 1.5, 2.0])
    above = rate_from_precursor(curve, 7.6, 0.75)
    assert math.isnan(above.value) and math.isnan(above.high)
    assert above.low == pytest.approx(curve[-1].rate)
    below = rate_from_precursor(curve, 0.1, 0.1)
    assert math.isnan(below.value) and math.isnan(below.low)
    assert below.high == pytest.approx(curve[0].rate)


def test_rates_without_slips_are_left_out():
    """A rate at which the model creeps (no leads) does not enter the inversion."""
    curve = _curve([1.0, 2.0, 3.0]) + [
        CurvePoint(1.0, math.nan, math.nan, 0, 8, math.nan, math.nan, "sliding")
    ]
    fit = rate_from_precursor(curve, 2.5, 0.05)
    assert fit.value == pytest.approx(10**-3.25, rel=1e-6)


def test_bad_input_is_refused_in_one_line():
    with pytest.raises(ParameterError, match="md_sem"):
        rate_from_precursor(_curve([1.0, 2.0]), 1.5, 0.0)
    with pytest.raises(ParameterError, match="draws"):
        precursor_curve(None, 0.01, 2.7, draws=1)


def test_the_pdes_lead_grows_with_the_noise_and_the_curve_stops_past_the_lead_asked():
    """At the paper's constants stronger noise starts the precursor earlier (measured: 1.1 at
    R = 1e-4, 3.2 at 1e-2 over a few slips); past ``stop_above`` no stronger noise is run."""
    curve = precursor_curve(
        None, 0.01, 2.7, rates=(1e-2, 1e-4, 1e-1), draws=2, slips=2, stop_above=2.0
    )
    assert [p.rate for p in curve] == [1e-4, 1e-2]  # in increasing order; 0.1 never run
    assert all(p.n == 2 for p in curve)
    assert curve[1].lead > curve[0].lead + 1.0
