"""The joint test of a model against the MD's slips (analysis/joint.py): its size where the
model is right, its power against a misfit that correlated statistics hide from separate
z-scores, and the per-slip vectors it is made from."""

import numpy as np
import pytest

from stickslip.analysis.joint import joint_test, slip_vectors
from stickslip.analysis.slips import detect_slips
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.reduced import run_reduced

NAMES = ("period", "onset_stress_ratio", "deflection_drop")
CORRELATED = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.9], [0.0, 0.9, 1.0]])


def test_a_right_model_is_rejected_at_the_rate_asked(rng):
    """200 MD samples of 30 slips from a known law; the model at its mean: p < 0.05 in about
    5 % of them (binomial: 10 +- 3 of 200)."""
    mean = np.array([80.0, 0.37, 0.7])
    scale = np.array([40.0, 0.04, 0.6])
    cov = CORRELATED * np.outer(scale, scale)
    p = [
        joint_test(rng.multivariate_normal(mean, cov, 30), mean, np.zeros((3, 3)), NAMES).p_value
        for _ in range(200)
    ]
    assert 3 <= sum(x < 0.05 for x in p) <= 22


def test_a_misfit_against_the_correlation_is_found_where_separate_z_scores_miss_it(rng):
    """Onset and drop correlate at 0.9 over the slips: a model with the onset one standard
    error high and the drop one low is 1 s.e. off in each, but jointly far off."""
    mean = np.zeros(3)
    slips = rng.multivariate_normal(mean, CORRELATED, 400)
    se = np.sqrt(np.diag(np.cov(slips, rowvar=False)) / 400)
    model = slips.mean(axis=0) + np.array([0.0, 1.0, -1.0]) * se
    test = joint_test(slips, model, np.zeros((3, 3)), NAMES)
    assert np.abs(test.z).max() == pytest.approx(1.0, abs=1e-9)
    assert test.dof == 3 and test.statistic > 15 and test.p_value < 0.01


def test_the_models_own_spread_enters_and_too_few_slips_give_no_verdict(rng):
    slips = rng.multivariate_normal(np.zeros(3), CORRELATED, 50)
    off = slips.mean(axis=0) + 0.5
    tight = joint_test(slips, off, np.zeros((3, 3)), NAMES)
    loose = joint_test(slips, off, np.eye(3), NAMES)  # a model whose prediction spreads by 1
    assert loose.statistic < tight.statistic and loose.p_value > tight.p_value
    few = joint_test(slips[:4], off, np.zeros((3, 3)), NAMES)
    assert np.isnan(few.statistic) and few.slips == 4


def test_slip_vectors_pair_each_complete_slip_with_the_period_to_the_next():
    run = run_reduced(ContinuumParameters(V0=0.03), Noise(1e-4), t_end=500)
    events = detect_slips(run)[1:]
    vectors = slip_vectors([run], NAMES)
    assert vectors.shape == (len(events) - 1, 3)
    assert vectors[:, 0] == pytest.approx(np.diff([e.onset for e in events]))
    assert vectors[:, 1] == pytest.approx([e.onset_stress_ratio for e in events[:-1]])
