"""What the plate rests on, sampled with each contact sample: the surface layer's velocity
along x and the grains that hold the plate.

The paper explains the irregular slips of its MD by the plate being "held by only a few
(30-40) grains in a stuck position"; whether a slip moves the whole layer at once or a part
of its length is the other half of that question. Each sample of the sheared run
(:mod:`stickslip.orchestrate.shear`) adds one row:

* the mean x-velocity of the grains whose centres lie within :data:`SURFACE_DEPTH` of the
  plate's bottom surface, in bins of :data:`X_BIN_WIDTH` along x (NaN in a bin without such
  grains);
* the grains touching the plate (a grain with a contact with any of the plate's disks), the
  grains all of whose plate contacts are stuck (|F_t| below the Coulomb limit, as
  :mod:`stickslip.orchestrate.profiles` counts them), the x force f that each touching
  grain exerts on the plate (normal and tangential parts of its plate contacts; their sum
  over Lx is the series' sigma) and their participation number (sum |f|)^2 / sum f^2: the
  number of grains that carry the plate's x load, ``n`` when all carry the same and 1 when
  one carries it all.

Counts are sums over MPI ranks; a grain whose plate contacts were computed on two ranks
counts on both (on one rank, as the studies run, the counts are exact).
"""

from __future__ import annotations

import numpy as np

from stickslip.core import mobilisation
from stickslip.core.grains import GRAIN_TYPE, PLATE_TYPE
from stickslip.core.runformat import Surface
from stickslip.orchestrate.snapshot import Snapshot, contact_forces

SURFACE_DEPTH = 2.0  # grains within this of the plate's bottom are the surface layer [d_p]
X_BIN_WIDTH = 2.0  # bins along x of about this width [d_p]
PLATE_COLUMNS = 5  # grains touching, grains stuck, sum f, sum |f|, sum f^2


def x_bins(Lx: float) -> int:
    """The number of bins along the plate's length ``Lx`` [d_p], each about
    :data:`X_BIN_WIDTH` wide."""
    return max(1, round(Lx / X_BIN_WIDTH))


def surface_row(snap: Snapshot, Lx: float, mu: float) -> np.ndarray:
    """This rank's sums for one sample: grain counts and summed x-velocities of the surface
    layer per x bin, then :data:`PLATE_COLUMNS` sums over the grains touching the plate
    (shape ``2 * x_bins(Lx) + PLATE_COLUMNS``; add over ranks, then :func:`close_row`)."""
    n = x_bins(Lx)
    local = snap.n_local
    grains = snap.local_grains
    depth = snap.y[:local] - snap.plate_bottom
    surface = grains & (depth >= -SURFACE_DEPTH)
    k = np.minimum((np.mod(snap.x[:local][surface], Lx) / Lx * n).astype(np.intp), n - 1)
    counts = np.bincount(k, minlength=n)
    vx = np.bincount(k, weights=snap.vx[surface], minlength=n)
    return np.concatenate([counts, vx, plate_sums(snap, Lx, mu)])


def plate_sums(snap: Snapshot, Lx: float, mu: float) -> np.ndarray:
    """Over the grains touching the plate (this rank's contacts): their number, the number
    whose every plate contact is stuck, and the sum, the sum of magnitudes and the sum of
    squares of the x force each exerts on the plate [m_p g]."""
    types_i, types_j = snap.types[snap.first], snap.types[snap.second]
    plate_first = (types_i == PLATE_TYPE) & (types_j == GRAIN_TYPE)
    plate_second = (types_j == PLATE_TYPE) & (types_i == GRAIN_TYPE)
    touching = plate_first | plate_second
    if not touching.any():
        return np.zeros(PLATE_COLUMNS)
    grain = np.where(plate_first, snap.second, snap.first)[touching]
    ids, which = np.unique(snap.ids[grain], return_inverse=True)
    fx_first, _ = contact_forces(snap, Lx, touching)  # the plate's contacts only
    on_plate = np.where(plate_first[touching], fx_first, -fx_first)
    classes = mobilisation.mobilisation_class(snap.fn[touching], snap.ft[touching], mu)
    sliding = np.bincount(which, weights=classes >= mobilisation.SLIDING_CLASS, minlength=ids.size)
    force = np.bincount(which, weights=on_plate, minlength=ids.size)
    return np.array(
        [
            ids.size,
            np.count_nonzero(sliding == 0),
            force.sum(),
            np.abs(force).sum(),
            (force**2).sum(),
        ]
    )


def close_row(summed: np.ndarray, n: int, Lx: float) -> tuple[np.ndarray, np.ndarray]:
    """From a row summed over ranks: (surface-layer mean x-velocity per bin [sqrt(g d_p)],
    NaN where a bin has no grains; touching grains, stuck grains, the grains' x force on the
    plate per unit length [m_p g/d_p], participation number)."""
    counts, vx = summed[:n], summed[n : 2 * n]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(counts > 0, vx / counts, np.nan)
    touching, stuck, total, magnitudes, squares = summed[2 * n :]
    participation = magnitudes**2 / squares if squares > 0 else 0.0
    return mean, np.array([touching, stuck, total / Lx, participation])


class SurfaceRecord:
    """The surface rows of a run, one per contact sample."""

    def __init__(self, Lx: float):
        self.Lx = Lx
        self.n = x_bins(Lx)
        self.on = True
        self.t: list[float] = []
        self.vx: list[np.ndarray] = []
        self.plate: list[np.ndarray] = []

    def continue_from(self, surface: Surface | None) -> None:
        """Start from the rows of a run being continued (a run begun without them goes on
        without them: its record stays off)."""
        if surface is None:
            self.on = False
            return
        self.t = [float(t) for t in surface.t]
        self.vx = list(surface.vx)
        columns = (surface.plate_grains, surface.plate_stuck, surface.force, surface.participation)
        self.plate = list(np.column_stack(columns))

    def add(self, t: float, summed: np.ndarray) -> None:
        """Add the row of the sample at ``t`` from its sums over ranks (nothing when off)."""
        if not self.on:
            return
        vx, plate = close_row(summed, self.n, self.Lx)
        self.t.append(float(t))
        self.vx.append(vx)
        self.plate.append(plate)

    def surface(self) -> Surface | None:
        if not self.on:
            return None
        plate = np.asarray(self.plate, dtype=float).reshape(-1, 4)
        return Surface(
            x=(np.arange(self.n) + 0.5) * self.Lx / self.n,
            t=np.asarray(self.t, dtype=float),
            vx=np.asarray(self.vx, dtype=np.float32).reshape(-1, self.n),
            plate_grains=plate[:, 0].astype(np.int32),
            plate_stuck=plate[:, 1].astype(np.int32),
            force=plate[:, 2],
            participation=plate[:, 3].astype(np.float32),
            depth=SURFACE_DEPTH,
        )
