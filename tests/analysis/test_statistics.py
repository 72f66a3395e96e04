"""Means with standard errors, distributions and their convergence."""

import math

import numpy as np
import pytest

from stickslip.analysis.statistics import (
    CONVERGENCE_BAND,
    block_means,
    ccdf,
    convergence,
    histogram,
    running_summary,
    summarize,
)


def test_summary_of_a_known_sample(rng):
    values = rng.normal(3.0, 0.5, 400)
    s = summarize(list(values) + [math.nan])
    assert s.n == 400
    assert s.std == pytest.approx(0.5, rel=0.1)
    assert s.sem == pytest.approx(s.std / 20)
    assert abs(s.mean - 3.0) < 3 * s.sem
    assert math.isnan(summarize([1.0]).sem) and summarize([]).n == 0


def test_block_means_of_contiguous_blocks():
    """Ten samples in three contiguous blocks of 4, 3 and 3 (the first the longer), each
    column of a profile series on its own."""
    x = np.arange(10.0)
    np.testing.assert_array_equal(block_means(x, 3), [1.5, 5.0, 8.0])
    profiles = np.column_stack([x, -2.0 * x])
    np.testing.assert_array_equal(
        block_means(profiles, 3), [[1.5, -3.0], [5.0, -10.0], [8.0, -16.0]]
    )


def test_ccdf_and_histogram_of_exponential_drops(rng):
    drops = rng.exponential(2.0, 5000)
    x, p = ccdf(drops)
    assert p[0] == 1.0 and np.all(np.diff(p) < 0)
    # P(X >= x) = exp(-x/2) for the exponential
    inside = x < 6
    np.testing.assert_allclose(p[inside], np.exp(-x[inside] / 2.0), atol=0.02)
    edges, density = histogram(drops, bins=20)
    assert np.sum(density * np.diff(edges)) == pytest.approx(1.0)


def test_running_summary_settles_as_one_over_root_n(rng):
    n, mean, sem = running_summary(rng.normal(1.0, 1.0, 1600))
    assert math.isnan(sem[0])
    assert sem[99] / sem[1599] == pytest.approx(4.0, rel=0.2)
    assert abs(mean[-1] - 1.0) < 4 * sem[-1]


def test_the_running_mean_rule_passes_independent_draws_with_a_known_mean(rng):
    values = rng.normal(3.0, 0.5, 60)
    c = convergence(values)
    assert c.verdict == "converged" and c.n == 60
    assert c.k == tuple(range(2, 61))
    assert c.mean == pytest.approx(np.mean(values)) and c.running_mean[-1] == pytest.approx(c.mean)
    assert c.sem == pytest.approx(np.std(values, ddof=1) / math.sqrt(60))
    assert c.running_sem[-1] == pytest.approx(c.sem)
    assert abs(c.mean - 3.0) < 3 * c.sem
    assert c.largest_deviation <= CONVERGENCE_BAND


def test_the_rule_passes_about_nineteen_of_twenty_stationary_sequences():
    """Calibration: iid sequences of 40 values pass about 94 % of the time (the docstring's
    number); a band of 1 SEM would pass about half."""
    verdicts = [
        convergence(np.random.default_rng(seed).exponential(2.0, 40)).verdict for seed in range(300)
    ]
    passed = verdicts.count("converged") / len(verdicts)
    assert 0.88 <= passed <= 0.99
    strict = [
        convergence(np.random.default_rng(seed).exponential(2.0, 40), band=1.0).verdict
        for seed in range(300)
    ]
    assert strict.count("converged") / len(strict) < 0.7


@pytest.mark.parametrize("n", [12, 40, 200])
def test_a_drifting_mean_is_not_converged(rng, n):
    """The mean grows along the sequence (e.g. a run whose layer keeps dilating): the early
    running means lie far below the final one."""
    values = 1.0 + 0.05 * np.arange(n) + rng.normal(0.0, 0.1, n)
    c = convergence(values)
    assert c.verdict == "not converged"
    assert c.largest_deviation > CONVERGENCE_BAND


def test_a_change_of_regime_is_not_converged(rng):
    values = np.concatenate([rng.normal(1.0, 0.1, 30), rng.normal(2.0, 0.1, 30)])
    assert convergence(values).verdict == "not converged"
    assert convergence(values[:30]).verdict == "converged"


def test_too_few_events_get_no_verdict_and_nan_is_left_out():
    c = convergence([1.0, math.nan, 2.0, 4.0, 3.0, 5.0])
    assert c.n == 5 and c.verdict == "too few events"
    assert c.k == (2, 3, 4, 5) and c.running_mean == pytest.approx((1.5, 7 / 3, 2.5, 3.0))
    assert convergence([]).n == 0 and math.isnan(convergence([2.0]).largest_deviation)
    assert convergence([2.0] * 8).verdict == "converged"
