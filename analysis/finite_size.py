"""How irregular the slips are against the system's length: coefficients of variation with
their errors, and their scaling CV ~ Lx^-alpha.

The paper explains its MD's irregular slips by the few (30-40) grains that hold the plate in
its small system. If that is a finite-size effect, the slips' spread relative to their mean
falls as the layer grows: for independent regions that fail together it would fall as
Lx^-1/2. The paper also attributes slips that end below m delta_*/kappa to the near-surface
layer's dilation: :func:`correlation` gives the correlation of each slip's dilation with its
size, with its interval. :func:`coefficient_of_variation` gives a statistic's CV over the
slips with a bootstrap standard error (seeded), :func:`cv_scaling` the exponent alpha of
CV ~ Lx^-alpha fitted by weighted least squares in log-log with its standard error and
chi^2, so that "alpha = 0" (no finite-size effect) and "alpha = 1/2" can be tested against
the data.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stickslip.core.validation import in_range, positive, raise_problems


def correlation(x: Sequence[float], y: Sequence[float]) -> tuple[float, float, float]:
    """Pearson's r of the pairs where both are finite, with its 95 % interval (Fisher's z,
    exact for normal pairs, approximate otherwise)."""
    a, b = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    both = np.isfinite(a) & np.isfinite(b)
    raise_problems([in_range("pairs", int(both.sum()), 4, 10**9)])
    r = float(np.corrcoef(a[both], b[both])[0, 1])
    z, half = math.atanh(min(max(r, -0.999999), 0.999999)), 1.96 / math.sqrt(both.sum() - 3)
    return r, math.tanh(z - half), math.tanh(z + half)


BOOTSTRAP = 2000
"""Bootstrap resamples of the slips for a CV's standard error."""


def coefficient_of_variation(
    values: Sequence[float], resamples: int = BOOTSTRAP, seed: int = 0
) -> tuple[float, float]:
    """The CV (standard deviation over mean) of the finite ``values`` and its bootstrap
    standard error (``resamples`` resamples with replacement, seeded)."""
    x = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    raise_problems([in_range("slips", x.size, 3, 10**9)])
    cv = float(np.std(x, ddof=1) / np.mean(x))
    rng = np.random.default_rng(seed)
    draws = rng.choice(x, size=(resamples, x.size), replace=True)
    boot = np.std(draws, axis=1, ddof=1) / np.mean(draws, axis=1)
    return cv, float(np.std(boot, ddof=1))


ONE_SIDED_95 = 1.6448536269514722
"""The standard normal's 95 % quantile."""


@dataclass(frozen=True)
class Scaling:
    """CV ~ Lx^-alpha: the exponent with its standard error, the fit's chi^2 and degrees of
    freedom (lengths - 2), and z of alpha against 0 and against 1/2."""

    alpha: float
    alpha_se: float
    chi2: float
    dof: int

    @property
    def z_none(self) -> float:
        """alpha against 0, no finite-size effect, in standard errors."""
        return self.alpha / self.alpha_se

    @property
    def z_half(self) -> float:
        """alpha against 1/2, independent regions, in standard errors."""
        return self.z_against(0.5)

    def z_against(self, alpha: float) -> float:
        """The fitted alpha against ``alpha``, in standard errors."""
        return (self.alpha - alpha) / self.alpha_se

    @property
    def upper_95(self) -> float:
        """alpha's 95 % one-sided upper bound (normal: alpha + 1.645 standard errors)."""
        return self.alpha + ONE_SIDED_95 * self.alpha_se


def cv_scaling(
    lengths: Sequence[float],
    cvs: Sequence[float],
    errors: Sequence[float],
    quantity: str = "CV",
) -> Scaling:
    """alpha of CV = c Lx^-alpha by weighted least squares of log CV on log Lx (the error of
    log CV is error/CV); two lengths give the line through them (chi^2 0, no dof). Any
    positive ``quantity`` with errors fits the same way (b = -alpha of a mean ~ Lx^b); its
    name is what a bad value's error says."""
    L, cv, e = (np.asarray(a, dtype=float) for a in (lengths, cvs, errors))
    raise_problems(
        [in_range("lengths", L.size, 2, 10**6)]
        + [positive("Lx", x) for x in L]
        + [positive(quantity, x) for x in cv]
        + [positive(f"{quantity} error", x) for x in e]
    )
    x, y, w = np.log(L), np.log(cv), (cv / e) ** 2
    design = np.column_stack([np.ones_like(x), -x])
    normal = design.T @ (w[:, None] * design)
    coef = np.linalg.solve(normal, design.T @ (w * y))
    covariance = np.linalg.inv(normal)
    chi2 = float(np.sum(w * (y - design @ coef) ** 2))
    return Scaling(float(coef[1]), float(math.sqrt(covariance[1, 1])), chi2, L.size - 2)
