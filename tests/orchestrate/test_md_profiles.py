"""Depth bins, the sliding criterion, and rho/v profiles from known contacts."""

import numpy as np
import pytest

from stickslip.core.grains import DepthBins
from stickslip.core.mobilisation import SLIDING_CLASS, mobilisation_class
from stickslip.orchestrate.profiles import ProfileAccumulator
from stickslip.orchestrate.snapshot import atom_indices


def test_a_contact_at_the_coulomb_limit_slides_and_one_below_it_sticks():
    fn = np.array([10.0, 10.0, -10.0, 4.0])
    ft = np.array([5.0, 5.0 * (1 - 1e-6), 5.0, 0.0])
    sliding = mobilisation_class(fn, ft, 0.5) == SLIDING_CLASS
    assert sliding.tolist() == [True, False, True, False]


def test_depth_bins_count_down_from_the_plate():
    bins = DepthBins(width=0.5, n=4)
    assert bins.centres.tolist() == [-0.25, -0.75, -1.25, -1.75]
    assert bins.index(np.array([0.1, -0.2, -0.6, -1.9, -7.0])).tolist() == [0, 0, 1, 3, 3]


def test_profiles_are_fractions_and_means_over_all_samples():
    acc = ProfileAccumulator(DepthBins(1.0, 3))
    # sample 1: bin 0 has 2 contacts (1 stuck), bin 1 has 1 stuck; grains in bins 0, 0, 2
    acc.add(
        0.0,
        np.array([-0.5, -0.7, -1.5]),
        np.array([True, False, True]),
        np.array([-0.2, -0.9, -2.5]),
        np.array([1.0, 3.0, 0.5]),
    )
    # sample 2: bin 0 has 2 stuck contacts; one grain in bin 0
    acc.add(1.0, np.array([-0.1, -0.3]), np.array([True, True]), np.array([-0.4]), np.array([5.0]))
    rho, v = acc.profiles(acc.counts)
    assert rho[:2] == pytest.approx([3 / 4, 1.0])
    assert np.isnan(rho[2])
    assert v == pytest.approx([(1.0 + 3.0 + 5.0) / 3, np.nan, 0.5], nan_ok=True)
    assert acc.times == [0.0, 1.0]
    acc.reset()
    assert acc.counts.sum() == 0 and acc.times == []


def test_atom_indices_find_ids_among_ghost_copies():
    ids = np.array([7, 3, 9, 3, 7])
    where = atom_indices(ids, np.array([3, 9, 7]))
    assert ids[where].tolist() == [3, 9, 7]
