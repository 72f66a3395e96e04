"""Step control, step counts, and landing a time step on a switch.

The integrators (:mod:`stickslip.continuum.bdf2`, which steps the PDE, and
:mod:`stickslip.continuum.reduced_steps`, the reduced model's) share the rules here: the
step-size controller (:class:`StepSizeController`: accept or reject a step from its error
norm, the next step's length, the retry after a failed step), and the landing on a switch.
An integrator takes a step, compares the system's switch values (stick <-> slip, or a change
of the model's regime) at its start and end, and if one changed sign takes the step again,
shorter, until it ends on the switch. Ending exactly there keeps the order of accuracy
across the switch and gives the switch's time to the series (slip onsets and re-sticks are
exact).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from stickslip.core.validation import in_range, raise_problems

LANDING_ITERATIONS = 40
LANDED = 1e-9  # a switch value this close to 0 (relative to its start) counts as landed


class StepFailure(RuntimeError):
    """A time step could not be taken: Newton did not converge, or a stage left the model's
    domain (the integrators retry shorter)."""


@dataclass(frozen=True)
class StepControl:
    """How the time step is chosen.

    Attributes
    ----------
    dt : float or None
        Fixed time step. None: adaptive steps.
    rtol : float
        Adaptive: local error allowed per step, relative to the watched observables.
    h_max : float
        Adaptive: the longest step.
    h_restart : float
        Adaptive: the first step after a switch.
    """

    dt: float | None = None
    rtol: float = 1e-5
    h_max: float = 0.3
    h_restart: float = 1e-3

    def __post_init__(self) -> None:
        raise_problems(
            [
                None if self.dt is None else in_range("dt", self.dt, 0.0, 10.0, low_open=True),
                in_range("rtol", self.rtol, 0.0, 0.1, low_open=True),
                in_range("h_max", self.h_max, 0.0, 1000.0, low_open=True),
                in_range("h_restart", self.h_restart, 0.0, 1.0, low_open=True),
            ]
        )

    @property
    def adaptive(self) -> bool:
        return self.dt is None

    def as_dict(self) -> dict:
        if self.adaptive:
            return {"dt": None, "rtol": self.rtol, "h_max": self.h_max, "h_restart": self.h_restart}
        return {"dt": self.dt, "rtol": None, "h_max": None, "h_restart": None}


SAFETY = 0.8  # adaptive steps aim at this fraction of the tolerance
SHRINK_LIMIT = 0.2  # the most a step shrinks (after a rejection) or falls to the next one
RETRY = 0.25  # a step that failed (StepFailure) is retried at this fraction of its length
SMALLEST_STEP = 1e-12  # relative to max(1, |t|): a failure below it is not retried
# the largest growth of the step from one step to the next, by the next step's BDF order,
# inside the known stability bounds on step ratios: 1 + sqrt(2) for variable-step BDF2
# (Grigorieff), 2.553 for BDF3 (Li and Liao, arXiv:2201.00527)
GROWTH_CAP = {2: 2.0, 3: 1.8}


class StepSizeController:
    r"""The step size of both integrators: accept or reject a step, the next step's length.

    A step of length h has the error norm ``err`` (its local error estimate over the
    tolerance: 1 is the tolerance; None without an estimate) scaling as h^p, p = ``power``.
    Its factor is  f = SAFETY err^(-1/p).

    * err > 1: the step is rejected and retried at  h max(SHRINK_LIMIT, f);
    * otherwise it is accepted, and the next step is

      .. math::

          h_\mathrm{next} = \min(h_\max,\ h \max(\mathrm{SHRINK\_LIMIT}, \min(G, f))),

      G = GROWTH_CAP of the next step's BDF order (G itself when err is 0 or None), or
      G = 1 right after a rejection or a failure (no reject/accept cycles);
    * a step that failed (:class:`StepFailure`) is retried at RETRY h, unless
      h < SMALLEST_STEP max(1, |t|), where the failure is raised.

    Fixed steps (``control.dt``) accept every step and return to dt after a retry.
    """

    def __init__(self, control: StepControl):
        self.adaptive, self.h_max = control.adaptive, control.h_max
        self.first = control.h_restart if control.adaptive else control.dt
        self.after_rejection = False

    def restart(self) -> float:
        """The first step, at the start and after each switch: h_restart, or dt."""
        return self.first

    def judge(self, h: float, err: float | None, power: int, order: int) -> tuple[bool, float]:
        """(accepted, the next step: the retry if rejected) for a step h of error norm err.

        ``power``: p of err ~ h^p; ``order``: the BDF order of the step after it (its
        growth cap).
        """
        if not self.adaptive:
            self.after_rejection = False
            return True, self.first
        # (comparisons, not min/max: this runs once per step of the reduced model)
        if err is not None and not err <= 1.0:  # also catches nan
            self.after_rejection = True
            shrink = SAFETY * err ** (-1.0 / power)
            return False, h * (shrink if shrink > SHRINK_LIMIT else SHRINK_LIMIT)
        cap = 1.0 if self.after_rejection else GROWTH_CAP[order]
        self.after_rejection = False
        grow = SAFETY * err ** (-1.0 / power) if err else cap
        if grow > cap:
            grow = cap
        elif grow < SHRINK_LIMIT:
            grow = SHRINK_LIMIT
        h_next = h * grow
        return True, h_next if h_next < self.h_max else self.h_max

    def retry(self, h: float, t: float, failure: StepFailure) -> float:
        """The step after a step h from time t failed with ``failure`` (raised if h is
        below the smallest step)."""
        if h < SMALLEST_STEP * max(1.0, abs(t)):
            raise failure
        self.after_rejection = True
        return RETRY * h


@dataclass
class Stats:
    steps: int = 0
    rejected: int = 0
    switches: int = 0


def sign(x: float) -> int:
    return int(x > 0) - int(x < 0)


def first_crossing(before: Sequence[float], after: Sequence[float]) -> int | None:
    """The switch crossed first in the step (by linear interpolation), or None."""
    crossed = [k for k in range(len(before)) if sign(after[k]) != sign(before[k])]
    if not crossed:
        return None
    return min(crossed, key=lambda i: before[i] / (before[i] - after[i]))


def land_on_first_switch(
    retake: Callable[[float], object],
    switches_of: Callable[[object], Sequence[float]],
    g_start: Sequence[float],
    y_end,
    g_end: Sequence[float],
    h: float,
    tolerance: float = LANDED,
):
    """Land on the switch crossed first in a step: (y, theta, switches crossed), or None.

    The first crossing by linear interpolation may be the wrong one: if the landed point
    shows another switch crossed well before (not within the landing tolerance), the step
    is landed again on that one, within the shorter step. Switches that the final point has
    just crossed as well are crossed there together, after the landed one. ``tolerance``:
    as in :func:`land_on_switch`.
    """
    k = first_crossing(g_start, g_end)
    if k is None:
        return None
    span = 1.0  # the step fraction of y_end
    for _ in range(4 * len(g_start)):  # each pass lands on an earlier switch
        y, theta = land_on_switch(
            lambda phi, span=span: retake(phi * span),
            lambda trial, k=k: switches_of(trial)[k],
            g_start[k],
            y_end,
            g_end[k],
            h * span,
            tolerance,
        )
        span *= theta
        g = switches_of(y)
        others = [j for j in range(len(g)) if j != k and sign(g[j]) != sign(g_start[j])]
        together = [j for j in others if abs(g[j]) <= tolerance * max(1.0, abs(g_start[j]))]
        earlier = [j for j in others if j not in together]
        if not earlier:
            return y, span, [k, *together]
        first = first_crossing([g_start[j] for j in earlier], [g[j] for j in earlier])
        k, y_end, g_end = earlier[first], y, g
    return y, span, [k, *together]


def land_on_switch(
    retake: Callable[[float], object],
    switch_of: Callable[[object], float],
    g_start: float,
    y_end,
    g_end: float,
    h: float,
    tolerance: float = LANDED,
):
    """Regula falsi (Illinois) on the step fraction theta until the step ends on the switch.

    ``retake(theta)`` takes the step again with length theta h (raising
    :class:`StepFailure` if it cannot); ``switch_of(y)`` is the crossed switch's value.
    Returns (y, theta) of the shortest retaken step found on the far side of the switch,
    within ``tolerance`` of it (times max(1, |its value at the step's start|)); raises
    :class:`StepFailure` if it finds none in ``LANDING_ITERATIONS``.
    """
    lo, g_lo, hi, g_hi = 0.0, g_start, 1.0, g_end
    tolerance *= max(1.0, abs(g_start))
    # the secant aims just past the switch (half the tolerance beyond it), where a step must
    # end; w_lo, w_hi are the switch values at the ends less that target, and the Illinois
    # rule halves the one at the end kept twice in a row, so that the iterates close in from
    # both sides instead of creeping in from one (a strongly curved switch value)
    target = 0.5 * tolerance * sign(g_end)
    w_lo, w_hi, kept = g_lo - target, g_hi - target, 0
    best, best_theta = y_end, 1.0
    for _ in range(LANDING_ITERATIONS):
        theta = lo - w_lo * (hi - lo) / (w_hi - w_lo)
        theta = min(max(theta, lo + 0.02 * (hi - lo)), hi - 0.02 * (hi - lo))
        try:
            trial = retake(theta)
        except StepFailure:
            hi = theta  # no solution this far: the crossing lies closer
            continue
        g = switch_of(trial)
        if sign(g) == sign(g_hi):
            hi, g_hi, best, best_theta = theta, g, trial, theta
            if abs(g) <= tolerance:
                return best, best_theta
            w_hi = g - target
            if kept == 1:
                w_lo *= 0.5
            kept = 1
        else:
            lo, g_lo = theta, g
            w_lo = g - target
            if kept == -1:
                w_hi *= 0.5
            kept = -1
        if (hi - lo) * h < 1e-12:
            return best, best_theta
    # the crossing was not found (retaken steps failed, or the switch value is too
    # nonlinear in the step): the integrator retries the whole step shorter
    raise StepFailure(f"no landing on the switch within the step of length {h:g}")
