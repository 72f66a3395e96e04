"""The rule that ends an MD run asked for a tolerance, and its coverage on synthetic
sequences (campaigns/stopping.py)."""

import math

import pytest

from stickslip.campaigns.stopping import MIN_EVENTS, StoppingRule, coverage
from stickslip.core.validation import ParameterError


def test_the_rule_waits_for_enough_events_and_a_small_enough_error():
    rule = StoppingRule(0.05)
    assert not rule.met(1.0, 0.01, MIN_EVENTS - 1)  # too few events, however small the error
    assert rule.met(1.0, 0.05, MIN_EVENTS)
    assert not rule.met(1.0, 0.0501, 100)
    assert rule.met(-2.0, 0.1, 100)  # relative to |mean|
    assert not rule.met(1.0, math.nan, 100)
    with pytest.raises(
        ParameterError, match=r"tolerance = 0.0 is outside the valid range \(0, 1\]"
    ):
        StoppingRule(0.0)


@pytest.mark.parametrize("relative_std, tolerance", [(0.3, 0.05), (0.6, 0.1)])
def test_independent_events_are_covered_near_the_normal_rate(relative_std, tolerance):
    """Stopping when the estimated error first drops below the target favours answers whose
    error is underestimated, and skewed events cover less than normal ones; waiting for 10
    events keeps the two-error interval's coverage near the normal 0.954 (measured 0.88 to
    0.92 here; the floor 0.85 is four Monte Carlo errors of 2000 trials below that), well
    above a rule that may stop after two events; and the events used match the plan
    (relative_std / tolerance)^2 to 25 %."""
    c = coverage(StoppingRule(tolerance), relative_std=relative_std, per_round=2, trials=2000)
    hasty = coverage(
        StoppingRule(tolerance, min_events=2), relative_std=relative_std, per_round=2, trials=2000
    )
    assert c["stopped_by_rule"] == 1.0
    assert 0.85 <= c["within_2_sem"] <= 0.97
    assert c["within_2_sem"] > hasty["within_2_sem"]
    planned = max(MIN_EVENTS, (relative_std / tolerance) ** 2)
    assert c["mean_events"] == pytest.approx(planned, rel=0.25)


def test_correlated_events_are_covered_less_often_and_coverage_says_so():
    """Events that remember the one before carry less information than their number: the
    standard error of independent events underestimates the error, and the coverage
    measured at the runs' own lag-one correlation falls below the independent one's."""
    rule = StoppingRule(0.05)
    free = coverage(rule, relative_std=0.3, per_round=4, trials=1500)
    linked = coverage(rule, relative_std=0.3, per_round=4, correlation=0.5, trials=1500)
    assert linked["within_2_sem"] < free["within_2_sem"] - 0.1


def test_the_same_seed_gives_the_same_coverage():
    rule = StoppingRule(0.1)
    a = coverage(rule, relative_std=0.4, per_round=3, trials=300, seed=7)
    b = coverage(rule, relative_std=0.4, per_round=3, trials=300, seed=7)
    assert a == b
