r"""One joint test of a model against the MD over several slip statistics at once.

The statistics of one slip are not independent (the drop sets the next period, the onset
stress the drop: correlations of 0.8 per slip in the MD), so separate z-scores count the same
misfit several times. The joint test takes the MD's covariance of the statistics over its
slips into account:

.. math::

    T^2 = d^T (\Sigma_{MD}/n + \Sigma_{model})^{-1} d, \qquad d = \bar x_{model} - \bar x_{MD},

with the MD's per-slip vectors (each complete slip and the period to the next onset, the
first slip of each run left out), :math:`\Sigma_{MD}` their sample covariance over the n
slips, and :math:`\Sigma_{model}` the covariance of the model's prediction (over draws of its
constants and noise). Under the hypothesis that the model is right, T^2 follows chi^2 with k
degrees of freedom (k statistics), for many slips; with few (n not much above k) the MD's
sample covariance is itself uncertain and the p-value is approximate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from stickslip.analysis.observables import CROSSCHECK, get
from stickslip.analysis.slips import detect_slips, per_event_values
from stickslip.core.runformat import Run


def slip_vectors(runs: Sequence[Run], names: Sequence[str] = CROSSCHECK, skip: int = 1):
    """Per slip, the observables ``names`` (per-event ones, :mod:`stickslip.analysis.
    observables`) of each complete slip that another follows (its period to that one), the
    first ``skip`` of each run left out: an array (slips, len(names))."""
    rows = []
    for run in runs:
        events = detect_slips(run)[skip:]
        for event, following in zip(events[:-1], events[1:], strict=True):
            if event.complete:
                values = per_event_values([event, following])  # the first of each list
                rows.append([values[get(name).key][0] for name in names])
    return np.asarray(rows, dtype=float).reshape(-1, len(names))


@dataclass(frozen=True)
class JointTest:
    """The joint test of one model at one scene.

    Attributes
    ----------
    names : tuple of str
        The statistics tested.
    difference : ndarray
        Model mean - MD mean of each.
    covariance : ndarray
        The covariance of the difference, Sigma_MD/n + Sigma_model.
    statistic : float
        T^2.
    dof : int
        The number of statistics (the rank of the covariance, where it is singular).
    p_value : float
        chi^2's tail probability at T^2 (approximate for few slips).
    slips : int
        The MD slips behind Sigma_MD.
    z : ndarray
        Each statistic's difference over its own standard error (the diagonal).
    """

    names: tuple[str, ...]
    difference: np.ndarray
    covariance: np.ndarray
    statistic: float
    dof: int
    p_value: float
    slips: int
    z: np.ndarray

    def as_dict(self) -> dict:
        return {
            "names": list(self.names),
            "T2": self.statistic,
            "dof": self.dof,
            "p": self.p_value,
            "slips": self.slips,
            "z": [float(x) for x in self.z],
        }


def joint_test(
    md_vectors: np.ndarray,
    model_mean: np.ndarray,
    model_covariance: np.ndarray,
    names: Sequence[str] = CROSSCHECK,
) -> JointTest:
    """T^2 of the model's mean against the MD's slips (module docstring). Statistics the model
    does not give (nan) are left out of the test; nan throughout where fewer than k + 2 MD
    slips or no statistic is left."""
    x = np.asarray(md_vectors, dtype=float)
    mean = np.asarray(model_mean, dtype=float)
    cov_model = np.atleast_2d(np.asarray(model_covariance, dtype=float))
    x = x[np.all(np.isfinite(x), axis=1)]
    keep = np.isfinite(mean) & np.all(np.isfinite(cov_model), axis=1)
    n, k = x.shape[0], int(keep.sum())
    if k == 0 or n < k + 2:
        nan = np.full(len(names), math.nan)
        return JointTest(
            tuple(names), nan, np.full((len(names),) * 2, math.nan), math.nan, k, math.nan, n, nan
        )
    d = mean[keep] - x[:, keep].mean(axis=0)
    cov = np.atleast_2d(np.cov(x[:, keep], rowvar=False)) / n + cov_model[np.ix_(keep, keep)]
    # a statistic without spread (or draws fewer than the statistics) leaves the covariance
    # singular: the test runs in the directions it has, its degrees of freedom their number
    scale = np.sqrt(np.diag(cov))
    scale = np.where(scale > 0, scale, 1.0)
    normal = cov / np.outer(scale, scale)
    rank = int(np.linalg.matrix_rank(normal, rtol=1e-10))
    statistic = float((d / scale) @ np.linalg.pinv(normal, rtol=1e-10) @ (d / scale))
    difference = np.full(len(names), math.nan)
    difference[keep] = d
    z = np.full(len(names), math.nan)
    z[keep] = d / np.sqrt(np.diag(cov))
    full = np.full((len(names), len(names)), math.nan)
    full[np.ix_(keep, keep)] = cov
    return JointTest(
        tuple(names), difference, full, statistic, rank, float(chi2.sf(statistic, rank)), n, z
    )
