"""The vertical load through a cut, from hand-made contacts."""

import numpy as np
import pytest

from stickslip.orchestrate.snapshot import Snapshot
from stickslip.orchestrate.stress import contact_load, hydrostatic_load

LX = 10.0


def snapshot(x, y, mass, types, first, second, fn, ft_x, ft_y) -> Snapshot:
    n = len(x)
    return Snapshot(
        t=0.0,
        x=np.array(x),
        y=np.array(y),
        radius=np.full(n, 0.5),
        mass=np.array(mass),
        types=np.array(types),
        ids=np.arange(1, n + 1),
        n_local=n,
        vx=np.zeros(n),
        first=np.array(first),
        second=np.array(second),
        fn=np.array(fn),
        ft_x=np.array(ft_x),
        ft_y=np.array(ft_y),
        ft=np.hypot(ft_x, ft_y),
        plate_bottom=10.0,
    )


def test_a_vertical_contact_carries_its_normal_force_across_the_cut():
    # atom 0 above atom 1; the contact is listed with either atom first
    for first, second in ((0, 1), (1, 0)):
        snap = snapshot(
            [1.0, 1.0], [2.0, 1.0], [1.0, 1.0], [1, 1], [first], [second], [5.0], [0.0], [0.0]
        )
        load = contact_load(snap, np.array([0.5, 1.5, 2.5]), LX)
        assert load == pytest.approx([0.0, 5.0 / LX, 0.0])


def test_an_inclined_contact_across_the_periodic_boundary_adds_its_tangential_force():
    # upper atom at x = 0.1, lower at x = Lx - 0.6: the minimum image puts the lower one 0.7
    # to the left and 0.7 below, so the contact is at 45 degrees
    s = np.sqrt(0.5)
    fn, ft = 4.0, 1.0  # tangential force on the upper atom along (-s, +s): upward part s*ft
    snap = snapshot(
        [0.1, LX - 0.6], [1.7, 1.0], [1.0, 1.0], [1, 1], [0], [1], [fn], [-s * ft], [s * ft]
    )
    assert contact_load(snap, np.array([1.3]), LX) == pytest.approx([(s * fn + s * ft) / LX])


def test_the_hydrostatic_load_is_the_weight_above_without_the_driver():
    snap = snapshot(
        [0, 1, 2, 3], [1.0, 2.0, 3.0, 9.0], [1.0, 2.0, 4.0, 100.0], [1, 1, 3, 4], [], [], [], [], []
    )
    assert hydrostatic_load(snap, np.array([0.5, 1.5, 2.5, 3.5]), LX) == pytest.approx(
        np.array([7.0, 6.0, 4.0, 0.0]) / LX
    )
