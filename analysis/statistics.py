"""Statistics over slip events: means with standard errors, distributions, and the
convergence of a mean with the number of events (the last-half running-mean rule); and the
block means of a correlated series, whose scatter gives a mean's standard error."""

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


def block_means(x: np.ndarray, n_blocks: int) -> np.ndarray:
    """The means along axis 0 of ``x`` cut into ``n_blocks`` contiguous blocks of (nearly)
    equal length (lengths differ by at most one; ``np.array_split``).

    Their scatter gives the standard error of a mean of correlated samples, right when a
    block is longer than the correlation time. Callers check that each block holds samples.
    """
    return np.array([b.mean(axis=0) for b in np.array_split(x, n_blocks, axis=0)])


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


CONVERGENCE_BAND = 2.0  # final standard errors the running mean may stray in the last half
CONVERGENCE_MIN_EVENTS = 6  # fewer values: no verdict
CONVERGENCE_RULE = (
    f"last-half running-mean rule: the mean of the first k values stays within "
    f"{CONVERGENCE_BAND:g} final standard errors of the final mean for every k from ceil(n/2) "
    f"to n; no verdict below n = {CONVERGENCE_MIN_EVENTS}"
)
VERDICTS = ("converged", "not converged", "too few events")


@dataclass(frozen=True)
class Convergence:
    """How the mean of one event statistic settles as events are added.

    Attributes
    ----------
    n, mean, sem : int, float, float
        Number of finite values, their mean and its standard error (all of them).
    k, running_mean, running_sem : tuple
        The mean and standard error of the first k values, for k = 2..n.
    largest_deviation : float
        The largest |mean of the first k - mean| over the last half (k >= ceil(n/2)), in
        units of ``sem`` (nan below 2 values).
    verdict : str
        "converged" if ``largest_deviation`` <= ``band``, "not converged" if not, "too few
        events" below ``min_events`` values.
    """

    n: int
    mean: float
    sem: float
    k: tuple[int, ...]
    running_mean: tuple[float, ...]
    running_sem: tuple[float, ...]
    largest_deviation: float
    verdict: str


def convergence(
    values, band: float = CONVERGENCE_BAND, min_events: int = CONVERGENCE_MIN_EVENTS
) -> Convergence:
    """The last-half running-mean rule (:data:`CONVERGENCE_RULE`) applied to ``values``.

    The running mean of the first k of n values must stay within ``band`` final standard
    errors of the final mean for every k from ceil(n/2) to n. For independent, identically
    distributed values the difference has standard deviation sigma (1/k - 1/n)^(1/2), one
    final standard error at k = n/2; with ``band`` = 2, seeded trials of normal values pass
    98.6 % of the time at n = 6, 96.6 % at 10, 94.0 % at 40 and 91.8 % at 400 (20,000 each;
    a band of 1 passes only about half), while a drift of the mean over the events, or a
    change of regime, moves the first half's running means away. With n = 6 a purely
    linear sequence (no noise) just fails; below that the rule cannot fail, hence
    ``min_events``.
    """
    n, mean, sem = running_summary(values)
    total = int(n.size)
    final = summarize(values)
    if total < 2:
        largest = math.nan
    else:
        half = mean[math.ceil(total / 2) - 1 :]
        deviation = float(np.max(np.abs(half - mean[-1])))
        if final.sem > 0:
            largest = deviation / final.sem
        else:
            largest = 0.0 if deviation == 0 else math.inf
    if total < min_events:
        verdict = VERDICTS[2]
    else:
        verdict = VERDICTS[0] if largest <= band else VERDICTS[1]
    return Convergence(
        n=total,
        mean=final.mean,
        sem=final.sem,
        k=tuple(int(x) for x in n[1:]),
        running_mean=tuple(float(x) for x in mean[1:]),
        running_sem=tuple(float(x) for x in sem[1:]),
        largest_deviation=largest,
        verdict=verdict,
    )
