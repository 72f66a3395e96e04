"""The surface row of a sample, from hand-made snapshots: the layer's velocity along x and
the grains that hold the plate."""

import numpy as np
import pytest

from stickslip.core import mobilisation
from stickslip.core.grains import GRAIN_TYPE, PLATE_TYPE
from stickslip.orchestrate.snapshot import Snapshot
from stickslip.orchestrate.surface import (
    SURFACE_DEPTH,
    SurfaceRecord,
    close_row,
    surface_row,
    x_bins,
)

LX, MU = 8.0, 0.5
PLATE_BOTTOM = 10.0


def snapshot(x, y, vx, types, first, second, fn, ft_x, ids=None) -> Snapshot:
    """Atoms ``x``, ``y``, ``types`` (IDs 1, 2, ... unless given), the first ``len(vx)`` of
    them local; contacts between atoms ``first`` and ``second``."""
    n = len(x)
    ft_x = np.asarray(ft_x, dtype=float)
    return Snapshot(
        t=0.0,
        x=np.asarray(x, dtype=float),
        y=np.asarray(y, dtype=float),
        radius=np.full(n, 0.5),
        mass=np.ones(n),
        types=np.asarray(types),
        ids=np.arange(1, n + 1) if ids is None else np.asarray(ids),
        n_local=len(vx),
        vx=np.asarray(vx, dtype=float),
        first=np.asarray(first, dtype=np.intp),
        second=np.asarray(second, dtype=np.intp),
        fn=np.asarray(fn, dtype=float),
        ft_x=ft_x,
        ft_y=np.zeros_like(ft_x),
        ft=np.abs(ft_x),
        plate_bottom=PLATE_BOTTOM,
    )


def test_the_surface_layer_is_binned_along_x_and_deeper_grains_left_out():
    top = PLATE_BOTTOM - 0.5
    snap = snapshot(
        x=[0.5, 1.5, 4.5, LX + 0.5, 2.5],  # the fourth has left the box: its image is at 0.5
        y=[top, top, top, top, PLATE_BOTTOM - SURFACE_DEPTH - 0.5],  # the last is deeper
        vx=[0.1, 0.3, 0.7, 0.5, 9.0],
        types=[GRAIN_TYPE] * 5,
        first=[],
        second=[],
        fn=[],
        ft_x=[],
    )
    n = x_bins(LX)
    vx, plate = close_row(surface_row(snap, LX, MU), n, LX)
    assert n == 4
    assert vx[0] == pytest.approx((0.1 + 0.3 + 0.5) / 3)  # bin [0, 2): three grains
    assert np.isnan(vx[1]) and vx[2] == pytest.approx(0.7) and np.isnan(vx[3])
    assert plate.tolist() == [0, 0, 0, 0]  # nobody touches the plate


def test_grains_touching_the_plate_are_counted_once_and_stuck_only_if_every_contact_is():
    limit = MU * 1.0  # fn = 1: the Coulomb limit of each contact
    # atoms 0-2 plate disks, 3 and 4 grains; grain 3 touches two disks (one contact sliding),
    # grain 4 one disk (stuck), listed with the grain first (the force on the grain)
    types = [PLATE_TYPE] * 3 + [GRAIN_TYPE] * 2
    snap = snapshot(
        x=[1, 3, 5, 2, 5],
        y=[PLATE_BOTTOM + 1] * 3 + [PLATE_BOTTOM - 0.5] * 2,
        vx=[0, 0, 0, 0, 0],
        types=types,
        first=[0, 1, 4, 3],
        second=[3, 3, 2, 4],  # the last is a grain-grain contact: not the plate's
        fn=[1.0, 1.0, 1.0, 1.0],
        ft_x=[-0.2, -limit, 0.3, 0.4],
    )
    _, plate = close_row(surface_row(snap, LX, MU), x_bins(LX), LX)
    touching, stuck, force, participation = plate
    assert touching == 2 and stuck == 1
    # x forces on the plate: grain 3 -0.2 - 0.5 = -0.7 (the normal forces of its two
    # inclined contacts cancel); grain 4, right below its disk, -0.3 (listed grain first)
    forces = np.array([-0.7, -0.3])
    assert force == pytest.approx(forces.sum() / LX)
    assert participation == pytest.approx(np.abs(forces).sum() ** 2 / (forces**2).sum())
    assert mobilisation.SLIDING_CLASS > 0


def test_sums_over_ranks_give_the_same_row_as_one_rank():
    top = PLATE_BOTTOM - 0.5
    # atoms: plate disks 1 and 2, grains 3 (x = 1) and 4 (x = 5), each touching a disk
    ids, x, y = [1, 2, 3, 4], [1, 5, 1, 5], [PLATE_BOTTOM + 1] * 2 + [top] * 2
    types, vx = [PLATE_TYPE, PLATE_TYPE, GRAIN_TYPE, GRAIN_TYPE], [0, 0, 0.2, 0.4]
    whole = snapshot(x, y, vx, types, first=[0, 1], second=[2, 3], fn=[1, 1], ft_x=[0.1, 0.3])
    # rank a owns disks 1, 2 and grain 3 (grain 4 a ghost) and computed the first contact;
    # rank b owns grain 4 (the disks and grain 3 its ghosts) and computed the second
    a = snapshot(x, y, vx[:3], types, first=[0], second=[2], fn=[1], ft_x=[0.1])
    o = [3, 0, 1, 2]  # b's atoms: its local grain first
    b = snapshot(
        *([q[i] for i in o] for q in (x, y)),
        [vx[3]],
        [types[i] for i in o],
        first=[2],  # disk 2
        second=[0],  # grain 4
        fn=[1],
        ft_x=[0.3],
        ids=[ids[i] for i in o],
    )
    n = x_bins(LX)
    one = close_row(surface_row(whole, LX, MU), n, LX)
    two = close_row(surface_row(a, LX, MU) + surface_row(b, LX, MU), n, LX)
    for mine, theirs in zip(one, two, strict=True):
        assert np.allclose(mine, theirs, equal_nan=True)


def test_a_record_goes_on_from_a_continued_run_and_stays_off_for_one_without():
    n = x_bins(LX)
    row = np.concatenate([np.ones(n), np.full(n, 0.5), [2, 1, -3.0, 3.0, 5.0]])
    first = SurfaceRecord(LX)
    first.add(0.1, row)
    again = SurfaceRecord(LX)
    again.continue_from(first.surface())
    again.add(0.2, row)
    surface = again.surface()
    assert surface.t.tolist() == pytest.approx([0.1, 0.2]) and surface.vx.shape == (2, n)
    assert surface.plate_grains.tolist() == [2, 2]
    assert surface.participation[0] == pytest.approx(1.8)
    assert surface.force == pytest.approx([-3.0 / LX] * 2)
    old = SurfaceRecord(LX)
    old.continue_from(None)
    old.add(0.3, row)
    assert old.surface() is None
