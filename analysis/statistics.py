"""Statistics over slip events: means with standard errors, distributions, convergence."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Summary:
    """Mean, standard error of the mean, standard deviation and count of finite values."""

    mean: float
    sem: float
    std: float
    n: int


def summarize(values) -> Summary:
    """Summary of the finite entries of ``values`` (nan fields where there are too few)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return Summary(math.nan, math.nan, math.nan, 0)
    if v.size == 1:
        return Summary(float(v[0]), math.nan, math.nan, 1)
    std = float(np.std(v, ddof=1))
    return Summary(float(v.mean()), std / math.sqrt(v.size), std, int(v.size))


def ccdf(values) -> tuple[np.ndarray, np.ndarray]:
    """Complementary cumulative distribution: sorted values x and P(X >= x)."""
    x = np.sort(np.asarray([v for v in values if math.isfinite(v)], dtype=float))
    return x, 1.0 - np.arange(x.size) / x.size


def histogram(values, bins: int | np.ndarray = 10) -> tuple[np.ndarray, np.ndarray]:
    """Probability density of the finite values: (bin edges, density)."""
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    density, edges = np.histogram(v, bins=bins, density=v.size > 0)
    return edges, density


def running_summary(values) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and standard error of the first n events, for n = 1..N: (n, mean, sem).

    How the estimate settles as events are added (noisy MD slips): the sem should fall as
    n^(-1/2) and the mean stay within it.
    """
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    n = np.arange(1, v.size + 1)
    mean = np.cumsum(v) / n
    second = np.cumsum(v * v) / n
    var = np.where(n > 1, (second - mean**2) * n / np.maximum(n - 1, 1), np.nan)
    return n, mean, np.sqrt(np.maximum(var, 0.0)) / np.sqrt(n)
