"""The rule that ends an MD run asked for a tolerance, and its measured coverage.

A run asked for a statistic's mean to a relative standard error goes in rounds (every
member of its ensemble one segment longer); after each round the pooled events are checked
against the :class:`StoppingRule`. Stopping when an estimated standard error first falls
below a target favours answers whose error is underestimated, so the rule waits for
``min_events`` events, and :func:`coverage` measures, on synthetic sequences of the
statistic's spread, how often the answer's interval holds the true mean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from stickslip.core.validation import in_range, positive, raise_problems

MIN_EVENTS = 10
"""The least number of pooled events before the rule may stop a run."""


@dataclass(frozen=True)
class StoppingRule:
    """Stop when the standard error of the pooled mean is at most ``tolerance`` times
    |mean|, once at least ``min_events`` events are pooled; checked after each round (each
    member one segment longer)."""

    tolerance: float
    min_events: int = MIN_EVENTS

    def __post_init__(self) -> None:
        raise_problems(
            [
                in_range("tolerance", self.tolerance, 0.0, 1.0, low_open=True),
                in_range("min_events", self.min_events, 2, 10**6),
            ]
        )

    def met(self, mean: float, sem: float, n: int) -> bool:
        return (
            n >= self.min_events
            and math.isfinite(sem)
            and math.isfinite(mean)
            and sem <= self.tolerance * abs(mean)
        )

    @property
    def text(self) -> str:
        return (
            f"stop when the standard error of the pooled mean is <= {self.tolerance:g} |mean| "
            f"with at least {self.min_events} events, checked after each round"
        )


def coverage(
    rule: StoppingRule,
    *,
    relative_std: float,
    per_round: int,
    max_events: int = 2000,
    correlation: float = 0.0,
    trials: int = 2000,
    seed: int = 1,
) -> dict:
    """How often the rule's answer covers the true mean, on synthetic event sequences.

    Each trial draws lognormal events of mean 1 and relative spread ``relative_std``
    (log-values an AR(1) sequence of lag-one ``correlation``), arriving ``per_round`` at a
    time; the rule is checked after each round, and the answer is the mean and standard
    error when it stops (or at ``max_events``). Returns the fractions of trials whose answer
    lies within one and two standard errors of the true mean (0.683 and 0.954 for a
    normal estimate), the mean number of events used, and the fraction stopped by the rule.
    """
    raise_problems(
        [
            positive("relative_std", relative_std),
            in_range("per_round", per_round, 1, 10**6),
            in_range("correlation", correlation, 0.0, 1.0, high_open=True),
        ]
    )
    rng = np.random.default_rng(seed)
    s2 = math.log1p(relative_std**2)
    mu, s = -0.5 * s2, math.sqrt(s2)
    burn_in = 0 if correlation == 0 else int(20 / (1 - correlation))
    within_1 = within_2 = stopped = 0
    used = 0
    for _ in range(trials):
        noise = rng.standard_normal(max_events + burn_in)
        a = correlation  # unit-variance AR(1): z_i = a z_{i-1} + sqrt(1 - a^2) noise_i
        z = lfilter([math.sqrt(1.0 - a * a)], [1.0, -a], noise)[burn_in:]
        x = np.exp(mu + s * z)
        csum, csum2 = np.cumsum(x), np.cumsum(x * x)
        n = per_round
        while True:
            mean = csum[n - 1] / n
            var = (csum2[n - 1] - n * mean * mean) / (n - 1) if n > 1 else math.nan
            sem = math.sqrt(max(var, 0.0) / n) if n > 1 else math.nan
            if rule.met(mean, sem, n):
                stopped += 1
                break
            if n + per_round > max_events:
                break
            n += per_round
        used += n
        within_1 += abs(mean - 1.0) <= sem
        within_2 += abs(mean - 1.0) <= 2 * sem
    return {
        "within_1_sem": float(within_1) / trials,
        "within_2_sem": float(within_2) / trials,
        "mean_events": used / trials,
        "stopped_by_rule": stopped / trials,
        "trials": trials,
        "relative_std": relative_std,
        "per_round": per_round,
        "correlation": correlation,
    }
