"""One sample of the particles and their contacts, read from a running LAMMPS instance.

Each MPI rank reads its own part: the contacts it computed (each contact is on exactly one
rank) and its local atoms, plus the ghost atoms that the contacts refer to. Quantities made
from a snapshot are sums that can be added over ranks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stickslip.core.grains import GRAIN_TYPE, WALL_DIAMETER
from stickslip.orchestrate.engine import Engine


@dataclass(frozen=True)
class Snapshot:
    """Particles and contacts at time ``t`` (this rank's share).

    Attributes
    ----------
    t : float
        Time. Units: sqrt(d_p/g).
    x, y, radius, mass, types : ndarray
        Position [d_p], radius [d_p], mass [m_p] and type of the local atoms followed by the
        ghost atoms (type 1 grain, 2 bottom, 3 plate, 4 driver).
    ids : ndarray of int
        Atom IDs, in the same order (periodic images of one atom share theirs).
    n_local : int
        Number of local atoms (the first ``n_local`` entries).
    vx : ndarray
        x-velocity of the local atoms. Units: sqrt(g d_p).
    first, second : ndarray of int
        Per contact, the indices of its two atoms in the arrays above.
    fn : ndarray
        Normal force per contact (> 0 repulsive). Units: m_p g.
    ft_x, ft_y, ft : ndarray
        Tangential force on the first atom (x, y components) and its magnitude. Units: m_p g.
    plate_bottom : float
        Height of the plate's bottom surface (its centre minus a wall radius). Units: d_p.
    """

    t: float
    x: np.ndarray
    y: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    types: np.ndarray
    ids: np.ndarray
    n_local: int
    vx: np.ndarray
    first: np.ndarray
    second: np.ndarray
    fn: np.ndarray
    ft_x: np.ndarray
    ft_y: np.ndarray
    ft: np.ndarray
    plate_bottom: float

    @property
    def contact_y(self) -> np.ndarray:
        """Height of each contact point, ``y_i + r_i/(r_i + r_j) (y_j - y_i)``. Units: d_p."""
        yi, yj = self.y[self.first], self.y[self.second]
        ri, rj = self.radius[self.first], self.radius[self.second]
        return yi + ri / (ri + rj) * (yj - yi)

    @property
    def local_grains(self) -> np.ndarray:
        """Mask of the local atoms that are grains."""
        return self.types[: self.n_local] == GRAIN_TYPE


def contact_forces(
    snap: Snapshot, Lx: float, which: np.ndarray | slice = slice(None)
) -> tuple[np.ndarray, np.ndarray]:
    """The x and y force of each contact (of those ``which`` selects) on its first atom: the
    normal force, repulsive, along the line of centres from the second atom to the first (the
    minimum image across the periodic x boundary of length ``Lx`` [d_p]), plus the tangential
    force. Units: m_p g.
    """
    i, j = snap.first[which], snap.second[which]
    dx = snap.x[i] - snap.x[j]
    dx -= Lx * np.round(dx / Lx)
    dy = snap.y[i] - snap.y[j]
    r = np.hypot(dx, dy)
    return dx / r * snap.fn[which] + snap.ft_x[which], dy / r * snap.fn[which] + snap.ft_y[which]


def atom_indices(ids: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """Index in ``ids`` of each ID in ``wanted`` (of any shape), through a table over the IDs
    (IDs repeated in ``ids``, periodic images of one atom, share their height and radius, so
    any of them will do). An ID missing from ``ids`` gives an index past its end."""
    slot = np.full(ids.max(initial=0) + 1, len(ids), dtype=np.intp)
    slot[ids] = np.arange(len(ids))
    return slot[wanted]


def take_snapshot(engine: Engine, t: float) -> Snapshot:
    """Read a snapshot from ``engine``; reading its contact computes computes them (once a
    step)."""
    forces = engine.local_array("contact", 4)
    pairs = engine.local_array("contact_atoms", 2).astype(np.int64)
    ids = engine.atoms("id", ghosts=True).astype(np.int64)
    pos = engine.atoms("x", ghosts=True)
    vx = engine.atoms("v")[:, 0]
    first, second = atom_indices(ids, pairs).T
    return Snapshot(
        t=t,
        x=pos[:, 0],
        y=pos[:, 1],
        radius=engine.atoms("radius", ghosts=True),
        mass=engine.atoms("rmass", ghosts=True),
        types=engine.atoms("type", ghosts=True),
        ids=ids,
        n_local=len(vx),
        vx=vx,
        first=first,
        second=second,
        fn=forces[:, 0],
        ft_x=forces[:, 1],
        ft_y=forces[:, 2],
        ft=forces[:, 3],
        plate_bottom=engine.variable("plate_height") - 0.5 * WALL_DIAMETER,
    )
