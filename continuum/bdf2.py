"""Variable-step BDF2 for the stick/slip models, with switches located in time.

The PDE (:mod:`stickslip.continuum.pde`) is an implicit system whose right-hand side changes form at
a few switches (stick <-> slip). This module steps any such system (the three-variable
reduced model has the same rules written out in :mod:`stickslip.continuum.reduced_steps`):

* steps solve  y_{n+1} - a1 y_n - a2 y_{n-1} = beta h F(y_{n+1})  (variable-step BDF2; backward
  Euler at the start and after each switch, where the history is dropped);
* a step that crosses a switch is taken again, shorter, until it ends on the switch (regula
  falsi on the step fraction), so a switch does not cost an order of accuracy;
* a step whose Newton iteration fails is retried at a quarter of its length (in fixed-step
  mode too; the following steps return to dt);
* adaptive steps hold the local error estimate (from the third divided difference of the
  system's chosen observables) to a relative tolerance, with the system's own step limit on
  top; fixed steps are possible. Steps are accepted or rejected, and the next one sized, by
  :class:`stickslip.continuum.stepping.StepSizeController`, the reduced model's controller
  too (here with the error's power 3, the BDF2 step's local error O(h^3), and BDF2's growth
  cap).

A system provides:

``solve(h, beta, history, guess, mode, forcing) -> y``
    Newton solve of one step (raise :class:`StepFailure` if it fails).
``combine(y1, c, y0) -> y``
    y1 + c (y0 - y1) in the system's own vector type (a numpy array for the PDE).
    Written so that a constant state stays exactly constant: the stuck state rho = 1 is an
    unstable fixed point, and round-off in the history would seed it like noise.
``switch_values(y, mode) -> sequence``
    One value per possible switch, each changing sign when that switch is crossed.
``mode_after(mode, k) -> mode``
    The mode after switch ``k``.
``enter(old_mode, new_mode, y) -> y``
    The state re-expressed in the variables of the new mode (often ``y`` itself).
``error_observables(y, mode) -> (values, reference scales)``
    What the error estimate watches (tuples of floats).
``max_step(mode) -> float``
    An extra limit on the next step (``inf`` if none); called after each accepted step.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from stickslip.continuum.stepping import (
    Stats,
    StepControl,
    StepFailure,
    StepSizeController,
    land_on_first_switch,
)


def bdf_coefficients(h: float, h_prev: float | None) -> tuple[float, float, float]:
    """(a1, a2, beta) of  y_{n+1} - a1 y_n - a2 y_{n-1} = beta h f(y_{n+1}).

    Variable-step BDF2 with omega = h/h_prev; backward Euler (1, 0, 1) when h_prev is None.
    """
    if h_prev is None:
        return 1.0, 0.0, 1.0
    w = h / h_prev
    return (1 + w) ** 2 / (1 + 2 * w), -(w**2) / (1 + 2 * w), (1 + w) / (1 + 2 * w)


class _History:
    """Accepted points since the last switch (newest last, at most four), with their
    watched observables and switch values, so each is computed once."""

    def __init__(self, system, t: float, y, mode):
        self.ts, self.ys = [t], [y]
        self.obs = [system.error_observables(y, mode)[0]]
        self.switch = system.switch_values(y, mode)

    def push(self, t: float, y, obs, switch) -> None:
        self.ts, self.ys, self.obs = (
            (self.ts + [t])[-4:],
            (self.ys + [y])[-4:],
            (self.obs + [obs])[-4:],
        )
        self.switch = switch


def integrate(
    system,
    y0,
    mode,
    t0: float,
    t_end: float,
    control: StepControl,
    record: Callable[[float, object, object], None],
    forcing: Callable[[float], object] = lambda h: None,
    progress: Callable[[float, float], None] | None = None,
) -> tuple[float, object, object, Stats]:
    """Step ``system`` from (t0, y0, mode) to t_end, calling ``record(t, y, mode)`` per step.

    ``mode`` in ``record`` is the one the step was taken in: a step that ends on a switch is
    recorded in the old mode, and the next step starts in the new one.

    ``forcing(h)`` gives the forcing increment of a step of length h (the noise); a step
    that is retried shorter reuses it, scaled.

    Returns the final (t, y, mode) and step counts.
    """
    stats = Stats()
    past = _History(system, t0, y0, mode)
    controller = StepSizeController(control)
    h = controller.restart()
    t, y = t0, y0
    quick = 0  # switches in a row after steps of almost no length
    while t < t_end - 1e-12 * max(1.0, abs(t_end)):
        h = min(h, t_end - t)
        if control.adaptive:
            h = min(h, system.max_step(mode))
        push = forcing(h)
        try:
            y_new = _solve(system, past, h, push, mode)
            obs, err = None, None
            if control.adaptive:
                obs, ref = system.error_observables(y_new, mode)
                err = _error(past, h, obs, ref, control.rtol)
            accepted, h_next = controller.judge(h, err, 3, 2)  # LTE O(h^3); BDF2 next
            if not accepted:
                stats.rejected += 1
                h = h_next
                continue
            y_new, h_taken, new_mode, obs, switch = _land(system, past, h, push, mode, y_new, obs)
        except StepFailure as failure:
            h = controller.retry(h, t, failure)
            stats.rejected += 1
            continue
        stats.steps += 1
        t += h_taken
        record(t, y_new, mode)  # the mode the step was taken in; a switch applies after it
        if isinstance(new_mode, list):
            stats.switches += 1
            quick = quick + 1 if h_taken < 1e-9 * max(1.0, abs(t)) else 0
            if quick > 100:
                raise StepFailure(f"the switches chatter at t = {t:g} (mode {mode})")
            new_mode, y_new = _cross(system, mode, y_new, new_mode)
            past = _History(system, t, y_new, new_mode)
            h = controller.restart()
        else:
            past.push(t, y_new, obs, switch)
            h = h_next
        y, mode = y_new, new_mode
        if progress is not None and stats.steps % 1000 == 0:
            progress(t, t_end)
    return t, y, mode, stats


def _cross(system, mode, y, switches: list[int]):
    """The mode and state after crossing ``switches`` (in order) at the state y."""
    for k in switches:
        new_mode = system.mode_after(mode, k)
        y = system.enter(mode, new_mode, y)
        mode = new_mode
    return mode, y


def _solve(system, past: _History, h, push, mode):
    ts, ys = past.ts, past.ys
    if len(ts) == 1:
        return system.solve(h, 1.0, ys[-1], ys[-1], mode, push)
    h_prev = ts[-1] - ts[-2]
    a1, a2, beta = bdf_coefficients(h, h_prev)
    y1, y0 = ys[-1], ys[-2]
    history = system.combine(y1, a2, y0)  # a1 y1 + a2 y0, as a1 + a2 = 1
    guess = system.combine(y1, -h / h_prev, y0)  # linear extrapolation
    return system.solve(h, beta, history, guess, mode, push)


def _land(system, past: _History, h, push, mode, y_new, obs):
    """The accepted step y_new of length h, landed on a switch if it crosses one.

    Returns (y, h taken, switches, observables of y, switch values of y): switches is the
    mode (unchanged) without a switch, else the list of switches crossed at the step's end
    (the last two are then None: the new mode recomputes them). ``obs``: y_new's watched
    observables, or None if not computed yet.
    """
    g1 = system.switch_values(y_new, mode)
    landed = land_on_first_switch(
        lambda theta: _solve(system, past, theta * h, None if push is None else theta * push, mode),
        lambda y: system.switch_values(y, mode),
        past.switch,
        y_new,
        g1,
        h,
    )
    if landed is None:
        if obs is None:
            obs = system.error_observables(y_new, mode)[0]
        return y_new, h, mode, obs, g1
    best, theta, crossed = landed
    return best, theta * h, crossed, None, None


def _error(past: _History, h: float, values, ref, rtol: float) -> float | None:
    """Local error estimate of the step, scaled so that 1 is the tolerance.

    From the last divided difference of the watched observables over the step's points:
    the third for BDF2 (LTE = (a1 h^3 + a2 (h + h_prev)^3) [y_{n+1}, .., y_{n-2}]), the
    second (h^2 [y_{n+1}, y_n, y_{n-1}]) while fewer than four points exist. The highest
    divided difference is sum_i y_i / prod_{j != i} (t_i - t_j), written out for three and
    four points.
    """
    ts, obs = past.ts, past.obs
    if len(ts) < 2:
        return None
    t_new = ts[-1] + h
    if len(ts) == 2:
        (t1, t2), (p1, p2), t3 = ts, obs, t_new
        weights = (
            1.0 / ((t1 - t2) * (t1 - t3)),
            1.0 / ((t2 - t1) * (t2 - t3)),
            1.0 / ((t3 - t1) * (t3 - t2)),
        )
        points = (p1, p2, values)
        factor = h * h
    else:
        t0, t1, t2, t3 = ts[-3], ts[-2], ts[-1], t_new
        p0, p1, p2 = obs[-3:]
        weights = (
            1.0 / ((t0 - t1) * (t0 - t2) * (t0 - t3)),
            1.0 / ((t1 - t0) * (t1 - t2) * (t1 - t3)),
            1.0 / ((t2 - t0) * (t2 - t1) * (t2 - t3)),
            1.0 / ((t3 - t0) * (t3 - t1) * (t3 - t2)),
        )
        points = (p0, p1, p2, values)
        a1, a2, _ = bdf_coefficients(h, t2 - t1)
        factor = a1 * h**3 + a2 * (t3 - t1) ** 3
    worst = 0.0
    for c in range(len(values)):
        d = 0.0
        for w, y in zip(weights, points, strict=True):
            d += w * y[c]
        e = abs(factor * d) / (rtol * (abs(values[c]) + ref[c]))
        if not e <= worst:  # also catches nan
            worst = e if math.isfinite(e) else math.inf
    return worst
