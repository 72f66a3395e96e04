"""Coefficients of variation with bootstrap errors, and their scaling with the length."""

import numpy as np
import pytest

from stickslip.analysis.finite_size import coefficient_of_variation, correlation, cv_scaling
from stickslip.core.validation import ParameterError


def test_the_cv_of_a_known_distribution_and_its_error_cover_the_truth():
    """Gamma slips of shape 4 (CV 0.5), 200 per sample: over 40 samples the 68 % interval of
    the bootstrap error covers 0.5 in 50-85 % of them."""
    covered = 0
    for seed in range(40):
        values = np.random.default_rng(seed).gamma(4.0, 1.0, 200)
        cv, se = coefficient_of_variation(values, resamples=500, seed=seed)
        covered += abs(cv - 0.5) <= se
    assert 20 <= covered <= 34


def test_a_cv_falling_as_one_over_the_square_root_of_the_length_gives_alpha_one_half():
    lengths = np.array([50.0, 100.0, 200.0, 400.0])
    cvs = 2.0 * lengths**-0.5
    fit = cv_scaling(lengths, cvs, 0.05 * cvs)
    assert fit.alpha == pytest.approx(0.5, abs=1e-9) and fit.chi2 == pytest.approx(0, abs=1e-9)
    assert fit.dof == 2 and abs(fit.z_half) < 1e-6 and fit.z_none > 10
    flat = cv_scaling(lengths, np.full(4, 0.6), np.full(4, 0.03))
    assert flat.alpha == pytest.approx(0.0, abs=1e-9) and abs(flat.z_half) > 5
    assert flat.z_against(flat.alpha + flat.alpha_se) == pytest.approx(-1.0)
    assert flat.upper_95 == pytest.approx(flat.alpha + 1.645 * flat.alpha_se, rel=1e-4)


def test_a_count_growing_with_the_length_gives_its_exponent_and_is_named_when_bad():
    lengths = np.array([50.0, 100.0, 200.0])
    grains = 0.5 * lengths**0.88
    assert -cv_scaling(lengths, grains, 0.02 * grains, "stuck grains").alpha == pytest.approx(0.88)
    with pytest.raises(ParameterError, match="stuck grains error"):
        cv_scaling(lengths, grains, [1.0, 0.0, 1.0], "stuck grains")


def test_too_few_slips_or_lengths_are_refused():
    with pytest.raises(ParameterError, match="slips"):
        coefficient_of_variation([1.0, 2.0])
    with pytest.raises(ParameterError, match="lengths"):
        cv_scaling([50.0], [0.5], [0.05])


def test_a_correlation_and_its_interval_cover_the_truth():
    """Normal pairs of correlation 0.6, 50 per sample: the 95 % interval covers 0.6 in 34-40
    of 40 samples; nan pairs are left out."""
    covered = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        x = rng.normal(size=50)
        y = 0.6 * x + 0.8 * rng.normal(size=50)
        r, low, high = correlation(np.append(x, np.nan), np.append(y, 1.0))
        covered += low <= 0.6 <= high
    assert 34 <= covered <= 40
