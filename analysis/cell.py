r"""The stress cell's steps, judged and pooled: which steps are steady, the fluid branch's
points over several cells (packings, dwell times) with errors from their spread, and the
edges of bistability those cells measured.

A step of the uniform-delta cell (:func:`stickslip.analysis.calibration.stress_steps`) enters
a fit only when it is steady by three criteria, each over the step's steady part (its last
``steady_fraction``) and each with its line in :data:`SteadinessCriteria`:

* **the wall's acceleration**: the inertial term m_w dV/dt (dV/dt from a straight line
  through the wall's speed) is at most ``max_inertial_fraction`` of the applied stress
  delta P: a wall that still speeds up or slows down is not in a steady flow;
* **the stress balance**: the stress the grains exert on the wall, measured, differs from the
  applied one by at most ``max_stress_mismatch`` of it (the same physics seen through the
  stress: what the grains do not take up accelerates the wall);
* **rho's drift**: the means of rho over the two halves of the steady part differ by at most
  ``max_rho_drift`` of their combined block errors (five blocks each): a layer whose rho
  still creeps is not at its steady state.

Solid steps (rho above :data:`stickslip.analysis.calibration.SOLID_RHO`) are not judged:
they enter no fit, only the edges, which depend on whether the layer flowed at all.

Pooled over cells, the fluid points of one applied delta scatter more than their block
errors say (packing to packing, dwell to dwell): :func:`pooled_fluid_points` adds the
between-cell variance, estimated from the deltas measured in several cells, to each point's
error. The edges (:func:`measured_edges`) are each cell's brackets of the solid's failure
(steps up) and the fluid's freezing (steps down); their estimate is the mean of the
brackets' midpoints, with an error from the spread over cells and the brackets' width.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stickslip.analysis.calibration import SOLID_RHO, StressSteps, block_mean
from stickslip.core.runformat import Run


@dataclass(frozen=True)
class SteadinessCriteria:
    """The lines a step's steady part must stay within (module docstring).

    Attributes
    ----------
    max_inertial_fraction : float
        Largest |m_w dV/dt| / (delta P). Default 0.02.
    max_stress_mismatch : float
        Largest |delta_applied - delta_measured| / delta_applied. Default 0.02.
    max_rho_drift : float
        Largest difference of rho's means over the two halves, in their combined errors.
        Default 3.
    """

    max_inertial_fraction: float = 0.02
    max_stress_mismatch: float = 0.02
    max_rho_drift: float = 3.0


CRITERIA = ("acceleration", "stress balance", "rho drift")


@dataclass(frozen=True)
class StepJudgement:
    """Each step's measures and which criteria it failed.

    Attributes
    ----------
    inertial_fraction, stress_mismatch, rho_drift : ndarray
        Per step, the three measures of :class:`SteadinessCriteria` (nan where not measured:
        a solid step, or too few samples).
    failed : tuple of tuple of str
        Per step, the names (:data:`CRITERIA`) of the criteria it failed; empty when steady.
    fluid : ndarray of bool
        The steps on the fluid branch.
    """

    inertial_fraction: np.ndarray
    stress_mismatch: np.ndarray
    rho_drift: np.ndarray
    failed: tuple[tuple[str, ...], ...]
    fluid: np.ndarray

    @property
    def steady(self) -> np.ndarray:
        """Steps that failed no criterion."""
        return np.array([not f for f in self.failed], dtype=bool)

    def removed(self, among: np.ndarray | None = None) -> dict[str, int]:
        """How many fluid steps each criterion removed (a step may fail several), of the
        steps ``among`` marks (default: all)."""
        keep = np.ones(len(self.failed), dtype=bool) if among is None else np.asarray(among)
        return {
            c: sum(c in f for f, k in zip(self.failed, keep, strict=True) if k) for c in CRITERIA
        }


def judge_steps(
    run: Run,
    steps: StressSteps,
    rho_t: np.ndarray,
    steady_fraction: float,
    criteria: SteadinessCriteria = SteadinessCriteria(),
) -> StepJudgement:
    """Judge every fluid step of a uniform-delta run by ``criteria`` (module docstring).

    Parameters
    ----------
    run : Run
        The cell's run: the parameters ``p`` and ``wall_mass``, the series ``t``, ``V``.
    steps : StressSteps
        Its steps' steady states (applied and measured delta, rho).
    rho_t : ndarray
        The layer's rho at each profile of the run (as the steps were formed from).
    steady_fraction : float
        The last fraction of each step that is its steady part.
    """
    p, m_w = float(run.parameters["p"]), float(run.parameters["wall_mass"])
    ts, V, tp = run.series.t, run.series.V, run.profiles.t
    fluid = steps.rho <= SOLID_RHO
    n = steps.delta.size
    inertial, mismatch, drift = (np.full(n, np.nan) for _ in range(3))
    failed = []
    for k in range(n):
        if not fluid[k]:
            failed.append(())
            continue
        begin = steps.t_end[k] - steady_fraction * (steps.t_end[k] - steps.t_start[k])
        part = (ts >= begin) & (ts < steps.t_end[k])
        slope = np.polyfit(ts[part], V[part], 1)[0] if part.sum() > 2 else math.nan
        inertial[k] = abs(m_w * slope) / (steps.delta[k] * p)
        mismatch[k] = abs(steps.delta[k] - steps.delta_measured[k]) / steps.delta[k]
        halves = np.array_split(rho_t[(tp >= begin) & (tp < steps.t_end[k])], 2)
        if min(len(h) for h in halves) >= 5:
            (a, sa), (b, sb) = (block_mean(h, 5) for h in halves)
            drift[k] = abs(b - a) / math.hypot(sa, sb) if sa + sb > 0 else math.inf
        bad = []
        if not inertial[k] <= criteria.max_inertial_fraction:
            bad.append(CRITERIA[0])
        if not mismatch[k] <= criteria.max_stress_mismatch:
            bad.append(CRITERIA[1])
        if not drift[k] <= criteria.max_rho_drift:
            bad.append(CRITERIA[2])
        failed.append(tuple(bad))
    return StepJudgement(inertial, mismatch, drift, tuple(failed), fluid)


@dataclass(frozen=True)
class FluidPoints:
    """The fluid branch's points from several cells, with errors that allow for the cells'
    spread.

    Attributes
    ----------
    delta, rho : ndarray
        Applied stress ratio and steady rho of each point (one per steady fluid step).
    rho_sem : ndarray
        Its error: the block error and the between-cell scatter in quadrature.
    block_sem : ndarray
        The block error alone.
    cell : tuple of str
        The cell each point came from.
    between_cell_sd : float
        The between-cell standard deviation added (0 when the points' block errors account
        for the spread, or no delta was measured twice).
    """

    delta: np.ndarray
    rho: np.ndarray
    rho_sem: np.ndarray
    block_sem: np.ndarray
    cell: tuple[str, ...]
    between_cell_sd: float


def pooled_fluid_points(
    cells: dict[str, tuple[StressSteps, np.ndarray]], decimals: int = 6
) -> FluidPoints:
    """The steady fluid steps of several cells as one set of points.

    ``cells``: name -> (its steps, a mask of the steps that enter: steady, fluid, not run
    away). The between-cell variance is the mean, over the deltas measured in two or more
    cells, of the points' sample variance less their mean squared block error (not below
    0); it is added to every point's squared error.
    """
    rows = []
    for name, (steps, keep) in cells.items():
        for k in np.flatnonzero(keep):
            rows.append((float(steps.delta[k]), float(steps.rho[k]), float(steps.rho_sem[k]), name))
    if not rows:
        empty = np.empty(0)
        return FluidPoints(empty, empty, empty, empty, (), 0.0)
    delta, rho, sem = (np.array([r[i] for r in rows]) for i in range(3))
    excess = []
    for value in np.unique(np.round(delta, decimals)):
        same = np.round(delta, decimals) == value
        if same.sum() >= 2:
            excess.append(np.var(rho[same], ddof=1) - np.mean(sem[same] ** 2))
    between = math.sqrt(max(0.0, float(np.mean(excess)))) if excess else 0.0
    return FluidPoints(
        delta, rho, np.sqrt(sem**2 + between**2), sem, tuple(r[3] for r in rows), between
    )


@dataclass(frozen=True)
class Edge:
    """A measured edge of bistability pooled over cells.

    Attributes
    ----------
    value, standard_error : float
        The mean of the cells' bracket midpoints, and its error: the spread of the midpoints
        over sqrt(cells) and the brackets' mean width over sqrt(12) (the grid of steps is
        common to the cells, so that part does not shrink with their number), in quadrature.
    brackets : tuple of (float, float)
        Each cell's bracket (the first it measured), in the order of ``cells``.
    cells : tuple of str
        The cells that measured one.
    """

    value: float
    standard_error: float
    brackets: tuple[tuple[float, float], ...]
    cells: tuple[str, ...]


def pooled_edge(brackets: dict[str, Sequence[tuple[float, float]]]) -> Edge | None:
    """The edge from each cell's first bracket (cells without one are left out); None if
    no cell measured it."""
    found = {name: tuple(b[0]) for name, b in brackets.items() if len(b)}
    if not found:
        return None
    lows, highs = (np.array([b[i] for b in found.values()]) for i in range(2))
    mids, width = 0.5 * (lows + highs), float(np.mean(highs - lows))
    spread = float(np.std(mids, ddof=1)) / math.sqrt(mids.size) if mids.size > 1 else 0.0
    return Edge(
        value=float(mids.mean()),
        standard_error=math.hypot(spread, width / math.sqrt(12.0)),
        brackets=tuple(found.values()),
        cells=tuple(found),
    )
