"""Depth profiles from particle data: the order parameter rho(y) and the velocity v(y).

The order parameter follows the definition of the paper's MD calibration (its Ref. [7],
Volfson, Tsimring and Aranson 2003): the fraction of contacts that are *not* sliding, i.e.
whose tangential force is below the Coulomb limit, |F_t| < mu |F_n|. LAMMPS's Cundall-Strack
history caps |F_t| at exactly mu |F_n|, so a contact counts as sliding when
|F_t| >= (1 - 1e-9) mu |F_n|. A contact sits at its contact point on the line of centres
(``y_i + r_i/(r_i + r_j) (y_j - y_i)``); contacts with the walls count too.

Depth y is measured from the plate's bottom surface (0 there, negative below), in bins of
equal height. Both profiles are averaged over x and over the samples of one output interval:
rho = (stuck contacts)/(contacts) and v = (sum of grain velocities)/(grains), counted over all
samples, so that each rank's counts can simply be summed over MPI ranks.
"""

from __future__ import annotations

import numpy as np

from stickslip.core.grains import DepthBins
from stickslip.orchestrate.snapshot import Snapshot

SLIDING_TOLERANCE = 1e-9


def sliding(fn: np.ndarray, ft: np.ndarray, mu: float) -> np.ndarray:
    """Mask of sliding contacts: |F_t| >= (1 - 1e-9) mu |F_n|.

    Parameters
    ----------
    fn, ft : ndarray
        Normal force and tangential force magnitude per contact. Units: m_p g.
    mu : float
        Coulomb friction coefficient.
    """
    return np.abs(ft) >= (1.0 - SLIDING_TOLERANCE) * mu * np.abs(fn)


class ProfileAccumulator:
    """Counts per bin over the samples of one output interval.

    ``counts`` rows: contacts, stuck contacts, grains, sum of grain x-velocities.
    """

    def __init__(self, bins: DepthBins):
        self.bins = bins
        self.counts = np.zeros((4, bins.n))
        self.times: list[float] = []

    def add(
        self,
        t: float,
        contact_depth: np.ndarray,
        stuck: np.ndarray,
        grain_depth: np.ndarray,
        grain_vx: np.ndarray,
    ) -> None:
        """Add one sample: depths of contacts (and which are stuck), of grains (and v_x)."""
        n = self.bins.n
        k = self.bins.index(contact_depth)
        self.counts[0] += np.bincount(k, minlength=n)
        self.counts[1] += np.bincount(k, weights=stuck.astype(float), minlength=n)
        g = self.bins.index(grain_depth)
        self.counts[2] += np.bincount(g, minlength=n)
        self.counts[3] += np.bincount(g, weights=grain_vx, minlength=n)
        self.times.append(t)

    def add_snapshot(self, snap: Snapshot, mu: float) -> None:
        """Add one snapshot: its contacts by contact point, its local grains by centre."""
        grains = snap.local_grains
        self.add(
            snap.t,
            snap.contact_y - snap.plate_bottom,
            ~sliding(snap.fn, snap.ft, mu),
            snap.y[: snap.n_local][grains] - snap.plate_bottom,
            snap.vx[grains],
        )

    @staticmethod
    def profiles(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rho, v) per bin from (summed) counts; NaN where a bin has no contacts/grains."""
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = np.where(counts[0] > 0, counts[1] / counts[0], np.nan)
            v = np.where(counts[2] > 0, counts[3] / counts[2], np.nan)
        return rho, v

    def reset(self) -> None:
        """Start a new interval."""
        self.counts[:] = 0.0
        self.times = []
