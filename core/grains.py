"""The MD's particles as run files and trajectories describe them: the atom types the decks
give (``lmp_inputs/prepare.lmp.j2``), the walls' disk size, and the depth bins of the stored
profiles. The MD (:mod:`stickslip.orchestrate`) writes by these and the analysis
(:mod:`stickslip.analysis.trajectory`) reads by them, so they sit on the ground floor.
"""

from __future__ import annotations

import numpy as np

GRAIN_TYPE = 1  # the grains
BOTTOM_TYPE = 2  # the bottom row's disks, frozen
PLATE_TYPE = 3  # the plate's disks, one rigid body
DRIVER_TYPE = 4  # the spring's far end, moved at V0
WALL_DIAMETER = 2.0  # bottom and plate disks: twice the mean grain diameter (the paper) [d_p]


class DepthBins:
    """``n`` bins of height ``width`` below the plate: bin k spans [-(k+1) w, -k w].

    Parameters
    ----------
    width : float
        Bin height. Units: d_p.
    n : int
        Number of bins (values deeper than the last bin go into it; above 0 into the first).
    """

    def __init__(self, width: float, n: int):
        self.width = width
        self.n = n

    @property
    def centres(self) -> np.ndarray:
        """Depth of each bin's centre (negative). Units: d_p."""
        return -(np.arange(self.n) + 0.5) * self.width

    def index(self, depth: np.ndarray) -> np.ndarray:
        """Bin of each depth (depth = height - plate bottom, <= 0 inside the layer)."""
        return np.clip(np.floor(-depth / self.width).astype(np.int64), 0, self.n - 1)
