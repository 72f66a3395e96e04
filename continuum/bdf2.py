"""Variable-step BDF2 for the stick/slip models, with switches located in time.

Both continuum models (:mod:`continuum.pde`, :mod:`continuum.reduced`) are implicit systems
whose right-hand side changes form at a few switches (stick <-> slip, and for the reduced
model the small-front cut-off). This module steps any such system:

* steps solve  y_{n+1} - a1 y_n - a2 y_{n-1} = beta h F(y_{n+1})  (variable-step BDF2; backward
  Euler at the start and after each switch, where the history is dropped);
* a step that crosses a switch is taken again, shorter, until it ends on the switch (regula
  falsi on the step fraction), so a switch does not cost an order of accuracy;
* a step whose Newton iteration fails is retried at a quarter of its length (in fixed-step
  mode too; the following steps return to dt);
* adaptive steps hold the local error estimate (from the third divided difference of the
  system's chosen observables) to a relative tolerance, with the system's own step limit on
  top; fixed steps are possible.

A system provides:

``solve(h, beta, history, guess, mode, forcing) -> y``
    Newton solve of one step (raise :class:`StepFailure` if it fails).
``switch_values(y, mode) -> sequence``
    One value per possible switch, each changing sign when that switch is crossed.
``mode_after(mode, k) -> mode``
    The mode after switch ``k``.
``enter(old_mode, new_mode, y) -> y``
    The state re-expressed in the variables of the new mode (often ``y`` itself).
``error_observables(y, mode) -> (values, reference scales)``
    What the error estimate watches.
``max_step(mode) -> float``
    An extra limit on the next step (``inf`` if none); called after each accepted step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from stickslip.validation import in_range, raise_problems


class StepFailure(RuntimeError):
    """Newton's method did not converge for a time step."""


def bdf_coefficients(h: float, h_prev: float | None) -> tuple[float, float, float]:
    """(a1, a2, beta) of  y_{n+1} - a1 y_n - a2 y_{n-1} = beta h f(y_{n+1}).

    Variable-step BDF2 with omega = h/h_prev; backward Euler (1, 0, 1) when h_prev is None.
    """
    if h_prev is None:
        return 1.0, 0.0, 1.0
    w = h / h_prev
    return (1 + w) ** 2 / (1 + 2 * w), -(w**2) / (1 + 2 * w), (1 + w) / (1 + 2 * w)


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
            return {"dt": None, "rtol": self.rtol, "h_max": self.h_max}
        return {"dt": self.dt, "rtol": None, "h_max": None}


@dataclass
class Stats:
    steps: int = 0
    rejected: int = 0
    switches: int = 0


def integrate(
    system,
    y0: np.ndarray,
    mode,
    t0: float,
    t_end: float,
    control: StepControl,
    record: Callable[[float, np.ndarray, object], None],
    forcing: Callable[[float], np.ndarray | None] = lambda h: None,
    progress: Callable[[float, float], None] | None = None,
) -> tuple[float, np.ndarray, object, Stats]:
    """Step ``system`` from (t0, y0, mode) to t_end, calling ``record(t, y, mode)`` per step.

    ``forcing(h)`` gives the forcing increment of a step of length h (the noise); a step
    that is retried shorter reuses it, scaled.

    Returns the final (t, y, mode) and step counts.
    """
    stats = Stats()
    ts, ys = [t0], [y0]  # accepted points since the last switch, newest last
    h = control.h_restart if control.adaptive else control.dt
    t, y = t0, y0
    while t < t_end - 1e-12 * max(1.0, abs(t_end)):
        h = min(h, t_end - t)
        if control.adaptive:
            h = min(h, system.max_step(mode))
        push = forcing(h)
        try:
            y_new, h_taken, err, new_mode = _step(system, ts, ys, h, push, mode, control)
        except StepFailure:
            if h < 1e-12 * max(1.0, abs(t)):
                raise
            stats.rejected += 1
            h *= 0.25
            continue
        if err is not None and err > 1.0:
            stats.rejected += 1
            h *= max(0.2, 0.9 * err ** (-1.0 / 3.0))
            continue
        stats.steps += 1
        t += h_taken
        if new_mode != mode:
            stats.switches += 1
            ts, ys = [t], [y_new]
            h = control.h_restart if control.adaptive else control.dt
        else:
            ts, ys = (ts + [t])[-4:], (ys + [y_new])[-4:]
            if control.adaptive:
                grow = 2.0 if not err else min(2.0, 0.9 * err ** (-1.0 / 3.0))
                h = min(control.h_max, h_taken * max(grow, 0.2))
            else:
                h = control.dt
        y, mode = y_new, new_mode
        record(t, y, mode)
        if progress is not None and stats.steps % 1000 == 0:
            progress(t, t_end)
    return t, y, mode, stats


def _solve(system, ts, ys, h, push, mode):
    if len(ts) == 1:
        return system.solve(h, 1.0, ys[-1], ys[-1], mode, push)
    h_prev = ts[-1] - ts[-2]
    a1, a2, beta = bdf_coefficients(h, h_prev)
    y1, y0 = ys[-1], ys[-2]
    history = a1 * y1 + a2 * y0
    guess = y1 + (h / h_prev) * (y1 - y0)
    return system.solve(h, beta, history, guess, mode, push)


def _step(system, ts, ys, h, push, mode, control):
    """One step, landing on a switch if it crosses one: (y, h taken, error, mode after)."""
    y_new = _solve(system, ts, ys, h, push, mode)
    err = _error(system, ts, ys, h, y_new, mode, control) if control.adaptive else None
    if err is not None and err > 1.0:
        return y_new, h, err, mode
    g0 = np.asarray(system.switch_values(ys[-1], mode), dtype=float)
    g1 = np.asarray(system.switch_values(y_new, mode), dtype=float)
    crossed = np.flatnonzero(np.sign(g1) != np.sign(g0))
    if crossed.size == 0:
        return y_new, h, err, mode
    # The first switch crossed (by linear interpolation), then regula falsi on the fraction.
    k = int(crossed[np.argmin(g0[crossed] / (g0[crossed] - g1[crossed]))])
    lo, g_lo, hi, g_hi = 0.0, g0[k], 1.0, g1[k]
    best, best_theta = y_new, 1.0
    for _ in range(40):
        theta = lo - g_lo * (hi - lo) / (g_hi - g_lo)
        theta = min(max(theta, lo + 0.02 * (hi - lo)), hi - 0.02 * (hi - lo))
        scaled = None if push is None else theta * push
        try:
            trial = _solve(system, ts, ys, theta * h, scaled, mode)
        except StepFailure:
            hi = theta  # no solution this far: the crossing lies closer
            continue
        g = float(system.switch_values(trial, mode)[k])
        if np.sign(g) == np.sign(g_hi):
            hi, g_hi, best, best_theta = theta, g, trial, theta
        else:
            lo, g_lo = theta, g
        if abs(g_hi) <= 1e-9 * max(1.0, abs(g0[k])) or (hi - lo) * h < 1e-12:
            break
    new_mode = system.mode_after(mode, k)
    return system.enter(mode, new_mode, best), best_theta * h, err, new_mode


def _error(system, ts, ys, h, y_new, mode, control) -> float | None:
    """Local error estimate of the step, scaled so that 1 is the tolerance."""
    if len(ts) < 2:
        return None
    pts_t = np.array(ts[-3:] + [ts[-1] + h])
    obs = [system.error_observables(v, mode)[0] for v in ys[-3:]]
    values, ref = system.error_observables(y_new, mode)
    dd = np.array(obs + [values], dtype=float)
    n = len(pts_t)
    for k in range(1, n):
        dd[k:] = (dd[k:] - dd[k - 1 : -1]) / (pts_t[k:] - pts_t[: n - k])[:, None]
    if n == 4:
        a1, a2, _ = bdf_coefficients(h, pts_t[-2] - pts_t[-3])
        lte = (a1 * h**3 + a2 * (pts_t[-1] - pts_t[-3]) ** 3) * dd[-1]
    else:
        lte = h * h * dd[-1]  # backward-Euler-sized estimate until four points exist
    scale = control.rtol * (np.abs(values) + ref)
    return float(np.max(np.abs(lte) / scale)) if math.isfinite(float(np.sum(lte))) else math.inf
