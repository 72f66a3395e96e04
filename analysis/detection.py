"""Finding slip intervals in a time series: three detectors and the smoothing they share.

Every detector returns sample index pairs ``(start, stop)``: ``start`` is the first sample of
the event, ``stop`` the first sample after it (``None`` if the series ends inside it).

* :func:`hysteresis_intervals` – a signal above ``on`` starts an event, below ``off`` ends it
  (``off <= on``: noise around one threshold cannot start and end events in a row). On the
  plate velocity with on = off = V_tr this is the continuum models' stick/slip switch.
* :func:`force_drop_intervals` – a fall of the spring force by at least ``drop`` from its
  running maximum, ended when the force turns up again by ``drop/4`` (a slip unloads the
  spring; creep and noise do not unload it that far).
* kinetic-energy bursts: :func:`hysteresis_intervals` on the plate's kinetic energy per unit
  length, m V^2/2 (see :func:`stickslip.analysis.slips.detect_slips`).

``smooth`` is a running mean over a time window (on uneven sampling too); ``min_duration``
drops events shorter than that.
"""

from __future__ import annotations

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


def _keep(t, intervals, min_duration):
    end = t[-1]
    return [
        (a, b)
        for a, b in intervals
        if (t[b] if b is not None else end) - t[a] >= min_duration or b is None
    ]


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
    return _keep(t, out, min_duration)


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
    return _keep(t, out, min_duration)
