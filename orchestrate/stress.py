"""The vertical normal stress through the layer, from the contact forces.

Cut the system by a horizontal line at height y. Everything above it (the plate and the grains
whose centres lie above y) is held up by the contacts that cross the cut, so the vertical
normal stress at y is

    P(y) = (1/Lx) * sum over contacts crossing y of the upward force on their upper atom,

the force per contact being its normal force along the line of centres plus its tangential
force. At rest, force balance makes P(y) equal the hydrostatic load

    W(y) = (M + sum of the masses of the grains above y) g / Lx,

(exactly, apart from the grains' and the plate's accelerations, which average out over time);
this is the at-rest acceptance check. Both are sums over contacts and local atoms, so each MPI
rank's share can be added.
"""

from __future__ import annotations

import numpy as np

from stickslip.core.grains import DRIVER_TYPE
from stickslip.orchestrate.snapshot import Snapshot, contact_forces


def contact_load(snap: Snapshot, cuts: np.ndarray, Lx: float) -> np.ndarray:
    """P at each cut height (this rank's contacts).

    Parameters
    ----------
    snap : Snapshot
        Particles and contacts.
    cuts : ndarray
        Heights of the cuts. Units: d_p.
    Lx : float
        Box length (periodic in x). Units: d_p.

    Returns
    -------
    ndarray
        Vertical normal stress at each cut, per unit length. Units: m_p g/d_p.
    """
    i, j = snap.first, snap.second
    dy = snap.y[i] - snap.y[j]
    _, fy_first = contact_forces(snap, Lx)  # the vertical force on the first atom
    upward_on_upper = np.where(dy > 0, fy_first, -fy_first)
    low = np.minimum(snap.y[i], snap.y[j])
    high = np.maximum(snap.y[i], snap.y[j])
    crossing = (low[None, :] < cuts[:, None]) & (high[None, :] > cuts[:, None])
    return crossing.astype(float) @ upward_on_upper / Lx


def hydrostatic_load(snap: Snapshot, cuts: np.ndarray, Lx: float) -> np.ndarray:
    """W at each cut height: weight (g = 1) of this rank's atoms above it per unit length.

    Counts grains and plate disks (the frozen bottom lies below every cut inside the layer;
    the driver, which only carries the spring's end, is left out).
    """
    n = snap.n_local
    keep = snap.types[:n] != DRIVER_TYPE
    y, mass = snap.y[:n][keep], snap.mass[:n][keep]
    above = y[None, :] > cuts[:, None]
    return above.astype(float) @ mass / Lx
