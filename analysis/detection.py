"""Finding slip intervals in a time series: two detectors and the smoothing they share.

Every detector returns sample index pairs ``(start, stop)``: ``start`` is the first sample of
the event, ``stop`` the first sample after it (``None`` if the series ends inside it).

* :func:`hysteresis_intervals` – a signal above ``on`` starts an event, below ``off`` ends it
  (``off <= on``: noise around one threshold cannot start and end events in a row). On the
  plate velocity with on = off = V_tr this is the continuum models' stick/slip switch.
* :func:`force_drop_intervals` – a fall of the spring force by at least ``drop`` from its
  running maximum, ended when the force turns up again by ``drop/4`` (a slip unloads the
  spring; creep and noise do not unload it that far).

``smooth`` is a running mean over a time window (on uneven sampling too); ``min_duration``
drops events shorter than that (:func:`drop_short`); :func:`merge_close` joins events
between which the signal rests for less than a given time (:func:`time_below`; the chatter
rule of :func:`stickslip.analysis.slips.detect_slips`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stickslip.core.validation import non_negative, positive, raise_problems


def smooth(t: np.ndarray, y: np.ndarray, window: float) -> np.ndarray:
    """Running mean of y over the time window [t - window/2, t + window/2] (0: unchanged)."""
    raise_problems([non_negative("smooth", window)])
    if window == 0 or len(t) < 2:
        return np.asarray(y, dtype=float)
    area = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])
    lo = np.clip(t - window / 2, t[0], t[-1])
    hi = np.clip(t + window / 2, t[0], t[-1])
    width = hi - lo
    mean = (np.interp(hi, t, area) - np.interp(lo, t, area)) / np.where(width > 0, width, 1.0)
    return np.where(width > 0, mean, y)


def drop_short(t: np.ndarray, intervals: list[tuple], min_duration: float) -> list[tuple]:
    """The intervals (tuples that start with the sample indices start, stop) lasting at
    least ``min_duration`` from their first sample to the first after them, and the one the
    series ends in (stop None), whatever its length."""
    return [iv for iv in intervals if iv[1] is None or t[iv[1]] - t[iv[0]] >= min_duration]


def time_below(t: np.ndarray, y: np.ndarray, level: float, t0: float, t1: float) -> float:
    """Time within [t0, t1] during which y, linear between its samples, is below ``level``."""
    lo, hi = np.maximum(t[:-1], t0), np.minimum(t[1:], t1)
    inside = hi > lo
    if not np.any(inside):
        return 0.0
    ta, tb, ya, yb = t[:-1][inside], t[1:][inside], y[:-1][inside], y[1:][inside]
    lo, hi = lo[inside], hi[inside]
    slope = (yb - ya) / (tb - ta)
    y_lo, y_hi = ya + slope * (lo - ta), ya + slope * (hi - ta)
    below_lo, below_hi = y_lo < level, y_hi < level
    crossed = below_lo != below_hi  # there y_hi - y_lo spans level - y_lo: a fraction in [0, 1]
    fraction = np.zeros_like(lo)
    np.divide(level - y_lo, y_hi - y_lo, out=fraction, where=crossed)
    cross = lo + fraction * (hi - lo)
    below = np.where(crossed, np.where(below_lo, cross - lo, hi - cross), 0.0)
    below = np.where(below_lo & below_hi, hi - lo, below)
    return float(np.sum(below))


def merge_close(
    intervals: list[tuple[int, int | None]],
    onsets: Sequence[float],
    ends: Sequence[float],
    rests: Sequence[float],
    gap: float,
) -> list[tuple[int, int | None, float, float]]:
    """Consecutive intervals between which the signal rests for less than ``gap``, joined.

    ``onsets`` and ``ends`` are the intervals' start and end times (an end is nan for the
    interval the series ends in); ``rests[i]`` is the rest time between intervals i and i + 1
    (at most the gap from the end of the one to the onset of the other). Returns
    (start, stop, onset, end) per joined interval: the first part's start and onset, the
    last part's stop and end. ``gap = 0`` joins none.
    """
    raise_problems([non_negative("gap", gap)])
    if len(rests) != max(len(intervals) - 1, 0):
        raise ValueError(f"{len(rests)} rest times for {len(intervals)} intervals")
    out: list[tuple[int, int | None, float, float]] = []
    for i, ((a, b), onset, end) in enumerate(zip(intervals, onsets, ends, strict=True)):
        if out and rests[i - 1] < gap:
            out[-1] = (out[-1][0], b, out[-1][2], end)
        else:
            out.append((a, b, onset, end))
    return out


def hysteresis_intervals(
    t: np.ndarray,
    signal: np.ndarray,
    on: float,
    off: float | None = None,
    min_duration: float = 0.0,
) -> list[tuple[int, int | None]]:
    """Events where ``signal`` rises to ``on`` and until it falls below ``off`` (<= on)."""
    off = on if off is None else off
    raise_problems(
        [positive("on", on), positive("off", off), non_negative("min_duration", min_duration)]
    )
    if off > on:
        raise_problems([f"off = {off!r} is above on = {on!r}; valid range (0, on]"])
    out, active, start = [], False, 0
    for i, value in enumerate(signal):
        if not active and value >= on:
            active, start = True, i
        elif active and value < off:
            active = False
            out.append((start, i))
    if active:
        out.append((start, None))
    return drop_short(t, out, min_duration)


def force_drop_intervals(
    t: np.ndarray, force: np.ndarray, drop: float, min_duration: float = 0.0
) -> list[tuple[int, int | None]]:
    """Falls of ``force`` by at least ``drop`` below its running maximum.

    An event starts at the maximum it falls from and ends at the minimum before the force
    rises again by ``drop/4``.
    """
    raise_problems([positive("drop", drop), non_negative("min_duration", min_duration)])
    out = []
    peak, i_peak = force[0], 0
    falling, low, i_low = False, 0.0, 0
    for i, f in enumerate(force):
        if not falling:
            if f >= peak:
                peak, i_peak = f, i
            elif peak - f >= drop:
                falling, low, i_low = True, f, i
        else:
            if f <= low:
                low, i_low = f, i
            elif f - low >= drop / 4:
                out.append((i_peak, i_low + 1 if i_low + 1 < len(force) else None))
                falling, peak, i_peak = False, f, i
    if falling:
        out.append((i_peak, None))
    return drop_short(t, out, min_duration)
