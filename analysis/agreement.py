"""Whether two MD runs of one scene agree statistically.

Granular runs of this LAMMPS are not reproduced bit for bit by a restart (the resumed run's
setup recomputes the contact forces from full-step velocities) nor by another number of MPI
ranks (forces are summed in another order): the runs part ways, chaotically, within a few
time units. What must agree is their statistics. Over a window of the series, the mean and
the spread (standard deviation) of a quantity are estimated from ``blocks`` consecutive
blocks of equal length, one mean and one standard deviation per block; their standard errors
come from the scatter over the blocks, which allows for correlations shorter than a block.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stickslip.analysis.statistics import Summary, block_means, summarize
from stickslip.core.runformat import Run


@dataclass(frozen=True)
class WindowStatistics:
    """Mean and spread of one series over a window, each with its standard error."""

    name: str
    mean: Summary
    spread: Summary


def window_statistics(run: Run, name: str, t_min: float, blocks: int = 10) -> WindowStatistics:
    """Block estimates of the mean and spread of ``run``'s series ``name`` for t >= t_min.

    Parameters
    ----------
    run : Run
        An MD run (``name`` is one of its series, e.g. ``"sigma"`` or ``"V"``).
    t_min : float
        Start of the window (leave out the transient). Units: sqrt(d_p/g).
    blocks : int
        Number of blocks the window is cut into (at least 2).
    """
    s = run.series
    values = getattr(s, name) if hasattr(s, name) else s.extra[name]
    window = np.asarray(values)[np.asarray(s.t) >= t_min]
    if blocks < 2 or len(window) < 2 * blocks:
        raise ValueError(
            f"blocks = {blocks} for {len(window)} samples after t = {t_min:g}; valid range "
            f"[2, {len(window) // 2}]"
        )
    return WindowStatistics(
        name,
        summarize(block_means(window, blocks)),
        summarize([p.std(ddof=1) for p in np.array_split(window, blocks)]),
    )


def discrepancy(a: WindowStatistics, b: WindowStatistics) -> tuple[float, float]:
    """The differences of the means and of the spreads of ``a`` and ``b``, each in units of
    its combined standard error (|d| <= 3 is agreement at three standard errors)."""
    return (
        abs(a.mean.mean - b.mean.mean) / math.hypot(a.mean.sem, b.mean.sem),
        abs(a.spread.mean - b.spread.mean) / math.hypot(a.spread.sem, b.spread.sem),
    )
