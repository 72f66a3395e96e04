r"""The equivalence rule: is a cheaper setting of a knob the same as the finest, to a tolerance?

A setting is **admitted** for a statistic when the 90 % confidence interval of its relative
difference from the finest setting,

.. math:: d = \frac{x}{x_0} - 1, \qquad
    s_d = \sqrt{(s/x_0)^2 + (x\,s_0/x_0^2)^2},\qquad d \pm z_{0.95}\,s_d,

lies inside +- the tolerance (two one-sided tests at 5 % each: the difference is shown to be
smaller than the tolerance both ways). It is **refused** when the interval lies wholly
beyond the tolerance (the difference is shown to be larger). Otherwise the data cannot tell
("not enough slips to tell"), and the verdict says how many times the slips behind the
errors it would take, errors falling as one over the square root of the slips (both
settings alike), for the interval to settle it either way at the measured difference. A
significance test ("within one standard error of the finest") is no such rule: a setting
that changes nothing passes it only as often as chance allows, and fewer slips make it
looser.

**Pairs** (:func:`paired_equivalence`): when each slip of the setting has a partner at the
finest, its next slip from the same saved state (:mod:`stickslip.analysis.branched`), the
difference is taken pair by pair, d = mean(x)/mean(x_0) - 1 with its error from the pairs'
scatter, and the interval uses Student's t on n - 1 degrees of freedom. Partners that are
alike (correlation r) make the interval narrower: sqrt(2 (1 - r)) times the independent one at
the same number of slips on each side.

**Looks.** A study that reads its verdict, finds it undecided and runs on until it decides
gets more than one chance to admit a setting that is in truth at the margin of the
tolerance. Each look's interval is then taken at :func:`confidence_after_looks` (Bonferroni
over the looks: at two looks 95 %, at three 96.7 %), so that over all of them that chance
stays at most 5 % each way. A verdict's ``more_slips`` is at its own look's confidence; running
on makes one more look, at a higher confidence, so it takes more than that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import norm, t

from stickslip.core.validation import positive, raise_problems

CONFIDENCE = 0.90
ADMITTED, REFUSED, UNDECIDED = "admitted", "refused", "not enough slips to tell"


@dataclass(frozen=True)
class Equivalence:
    """One setting against the finest for one statistic.

    Attributes
    ----------
    difference : float
        The relative difference d = x/x_0 - 1.
    low, high : float
        Its confidence interval (at ``confidence``).
    tolerance : float
        The relative tolerance asked.
    verdict : str
        :data:`ADMITTED`, :data:`REFUSED` or :data:`UNDECIDED`.
    more_slips : float
        For an undecided one, the factor of slips (over those behind the errors now) that
        would settle it at the measured difference; 1 where decided, inf where the difference
        sits on the tolerance itself.
    confidence : float
        The interval's confidence (:data:`CONFIDENCE`, or more after several looks).
    """

    difference: float
    low: float
    high: float
    tolerance: float
    verdict: str
    more_slips: float
    confidence: float = CONFIDENCE

    def text(self) -> str:
        """The verdict in words, with the interval."""
        interval = f"[{self.low:+.3g}, {self.high:+.3g}] against +-{self.tolerance:g}"
        if self.verdict != UNDECIDED:
            return (
                f"{self.verdict} ({100 * self.confidence:.3g} % interval of the relative "
                f"difference {interval})"
            )
        more = (
            "no number of slips"
            if math.isinf(self.more_slips)
            else (f"about {self.more_slips:.2g}x the slips")
        )
        return f"{self.verdict}: {interval}; {more} would settle it"


def equivalence(
    value: float,
    sem: float,
    finest: float,
    finest_sem: float,
    tolerance: float,
    confidence: float = CONFIDENCE,
) -> Equivalence:
    """The rule of the module docstring for a setting's ``value`` +- ``sem`` against the finest
    setting's ``finest`` +- ``finest_sem``, at a relative ``tolerance``.

    Raises
    ------
    ParameterError
        A tolerance not positive, a finest value of 0 (no relative difference), or errors
        negative.
    """
    raise_problems(
        [
            positive("tolerance", tolerance),
            positive("|finest value|", abs(finest)),
            None if sem >= 0 and finest_sem >= 0 else f"sem = {sem}, {finest_sem}: valid >= 0",
        ]
    )
    d = value / finest - 1.0
    s = math.hypot(sem / finest, value * finest_sem / finest**2)
    return _verdict(d, s, float(norm.ppf(1.0 - (1.0 - confidence) / 2.0)), tolerance, confidence)


def paired_equivalence(
    values, finest_values, tolerance: float, confidence: float = CONFIDENCE
) -> Equivalence:
    r"""The rule for paired slips (module docstring): ``values[i]`` of the setting and
    ``finest_values[i]`` at the finest from one state. With d = mean(x)/mean(x_0) - 1, each
    pair's linearised share u_i = (x_i - (1 + d) x_{0,i})/mean(x_0) gives the error
    s_d = std(u)/sqrt(n), and the interval is d +- t_{0.95, n-1} s_d.

    Raises
    ------
    ParameterError
        Unequal lengths, fewer than 3 pairs, a tolerance not positive or a finest mean of 0.
    """
    x, x0 = np.asarray(values, dtype=float), np.asarray(finest_values, dtype=float)
    n = len(x)
    raise_problems(
        [
            positive("tolerance", tolerance),
            None if len(x0) == n else f"values: {n} against {len(x0)} finest; valid: pairs",
            None if n >= 3 else f"pairs = {n}: valid >= 3",
        ]
    )
    mean0 = float(x0.mean())
    raise_problems([positive("|finest mean|", abs(mean0))])
    d = float(x.mean()) / mean0 - 1.0
    u = (x - (1.0 + d) * x0) / mean0
    s = float(u.std(ddof=1)) / math.sqrt(n)
    z = float(t.ppf(1.0 - (1.0 - confidence) / 2.0, n - 1))
    return _verdict(d, s, z, tolerance, confidence)


def confidence_after_looks(looks: int, confidence: float = CONFIDENCE) -> float:
    """The confidence of each look's interval in a study whose verdict was read ``looks``
    times, at growing numbers of slips, each undecided look followed by more runs (module
    docstring): 1 - (1 - ``confidence``)/looks, so that a setting at the margin of the
    tolerance is admitted by any of the looks with a chance of at most (1 - ``confidence``)/2
    each way (Bonferroni).

    Raises
    ------
    ParameterError
        ``looks`` below 1.
    """
    raise_problems([None if looks >= 1 else f"looks = {looks}: valid >= 1"])
    return 1.0 - (1.0 - confidence) / looks


def _verdict(d: float, s: float, z: float, tolerance: float, confidence: float) -> Equivalence:
    """The verdict for a relative difference ``d`` with error ``s`` and interval d +- z s."""
    low, high = d - z * s, d + z * s
    if -tolerance < low and high < tolerance:
        return Equivalence(d, low, high, tolerance, ADMITTED, 1.0, confidence)
    if low >= tolerance or high <= -tolerance:
        return Equivalence(d, low, high, tolerance, REFUSED, 1.0, confidence)
    gap = abs(abs(d) - tolerance)  # what z s must shrink to, either way
    more = math.inf if gap == 0 else (z * s / gap) ** 2
    return Equivalence(d, low, high, tolerance, UNDECIDED, more, confidence)


def slips_to_decide(
    relative_std: float, tolerance: float, difference: float = 0.0, confidence: float = CONFIDENCE
) -> float:
    """The slips per setting (both settings alike) for the rule to admit a setting whose true
    relative ``difference`` from the finest is as given, at a statistic's ``relative_std``
    over single slips (its standard deviation over its mean): the n at which
    z_0.95 * relative_std * sqrt(2/n) = tolerance - |difference| (inf if the difference
    is not inside the tolerance)."""
    raise_problems([positive("tolerance", tolerance), positive("relative_std", relative_std)])
    room = tolerance - abs(difference)
    if room <= 0:
        return math.inf
    z = float(norm.ppf(1.0 - (1.0 - confidence) / 2.0))
    return 2.0 * (z * relative_std / room) ** 2
