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
samples, so that each rank's counts can simply be summed over MPI ranks. Beside them each bin
counts its contacts per class of mobilisation |F_t|/(mu |F_n|)
(:mod:`stickslip.core.mobilisation`), from which rho is formed afterwards at any sliding
tolerance.
"""

from __future__ import annotations

import numpy as np

from stickslip.core import mobilisation
from stickslip.core.grains import DepthBins
from stickslip.core.runformat import Profiles
from stickslip.orchestrate.snapshot import Snapshot

N_CLASSES = mobilisation.EDGES.size - 1


class ProfileAccumulator:
    """Counts per bin over the samples of one output interval.

    ``counts`` rows: contacts, stuck contacts, grains, sum of grain x-velocities, then the
    contacts of each mobilisation class (:data:`stickslip.core.mobilisation.EDGES`).
    """

    def __init__(self, bins: DepthBins):
        self.bins = bins
        self.counts = np.zeros((4 + N_CLASSES, bins.n))
        self.times: list[float] = []

    def add(
        self,
        t: float,
        contact_depth: np.ndarray,
        stuck: np.ndarray,
        grain_depth: np.ndarray,
        grain_vx: np.ndarray,
        classes: np.ndarray | None = None,
    ) -> None:
        """Add one sample: depths of contacts (which are stuck, and their mobilisation
        classes), of grains (and v_x)."""
        n = self.bins.n
        k = self.bins.index(contact_depth)
        self.counts[0] += np.bincount(k, minlength=n)
        self.counts[1] += np.bincount(k, weights=stuck.astype(float), minlength=n)
        if classes is not None:
            cells = np.bincount(classes * n + k, minlength=N_CLASSES * n)
            self.counts[4:] += cells.reshape(N_CLASSES, n)
        g = self.bins.index(grain_depth)
        self.counts[2] += np.bincount(g, minlength=n)
        self.counts[3] += np.bincount(g, weights=grain_vx, minlength=n)
        self.times.append(t)

    def add_snapshot(self, snap: Snapshot, mu: float) -> None:
        """Add one snapshot: its contacts by contact point, its local grains by centre."""
        grains = snap.local_grains
        classes = mobilisation.mobilisation_class(snap.fn, snap.ft, mu)
        self.add(
            snap.t,
            snap.contact_y - snap.plate_bottom,
            classes < mobilisation.SLIDING_CLASS,  # static at the MD's own 1e-9
            snap.y[: snap.n_local][grains] - snap.plate_bottom,
            snap.vx[grains],
            classes,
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


class ProfileRecord:
    """The profiles of a run, one per output interval: rho, v and the mobilisation counts
    (shape (profiles, bins, classes); None when the run was begun without them)."""

    def __init__(self, bins: DepthBins):
        self.bins = bins
        self.t: list[float] = []
        self.rho: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.mobilisation: list[np.ndarray] | None = []

    def continue_from(self, profiles: Profiles | None) -> None:
        """Start from the profiles of a run being continued (a run written before the
        mobilisation counts goes on without them)."""
        if profiles is None:
            return
        self.t = [float(t) for t in profiles.t]
        self.rho = list(profiles.rho)
        self.v = list(profiles.v)
        self.mobilisation = None if profiles.mobilisation is None else list(profiles.mobilisation)

    def close(self, counts: np.ndarray, times: list[float]) -> None:
        """Add the profile of one interval from its (summed) counts and sample times."""
        rho, v = ProfileAccumulator.profiles(counts)
        self.t.append(float(np.mean(times)))
        self.rho.append(rho)
        self.v.append(v)
        if self.mobilisation is not None:  # a copy: the accumulator's counts are reset
            self.mobilisation.append(counts[4:].T.copy())

    def profiles(self) -> Profiles:
        n = self.bins.n
        return Profiles(
            y=self.bins.centres,
            t=np.asarray(self.t, dtype=float),
            rho=np.asarray(self.rho, dtype=np.float32).reshape(-1, n),
            v=np.asarray(self.v, dtype=np.float32).reshape(-1, n),
            mobilisation=None
            if self.mobilisation is None
            else np.asarray(self.mobilisation, dtype=np.float32).reshape(-1, n, N_CLASSES),
        )
