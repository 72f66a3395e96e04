"""Means with standard errors, distributions and their convergence."""

import math

import numpy as np
import pytest

from analysis.statistics import ccdf, histogram, running_summary, summarize


def test_summary_of_a_known_sample(rng):
    values = rng.normal(3.0, 0.5, 400)
    s = summarize(list(values) + [math.nan])
    assert s.n == 400
    assert s.std == pytest.approx(0.5, rel=0.1)
    assert s.sem == pytest.approx(s.std / 20)
    assert abs(s.mean - 3.0) < 3 * s.sem
    assert math.isnan(summarize([1.0]).sem) and summarize([]).n == 0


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
