"""Slip events and their statistics, from any run file's time series.

A slip starts when the plate velocity rises to ``v_on`` and ends when it falls below
``v_off`` (hysteretic thresholds; for the continuum models both are the model's V_tr, so an
event is exactly a slip phase). Crossing times are interpolated linearly between samples,
and the stress and deflection at onset and re-stick are taken at those times.

Statistics leave out the first ``skip`` slips (default 1: the spring starts unloaded, so the
first slip starts from a longer loading than the rest).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from stickslip.runformat import Run
from stickslip.validation import non_negative, positive, raise_problems


@dataclass(frozen=True)
class SlipEvent:
    """One slip: from V >= v_on to V < v_off.

    Attributes
    ----------
    onset, end : float
        Times of the crossings (``end`` is nan if the run ends while slipping).
    onset_stress_ratio : float
        |sigma|/m at onset, i.e. delta(0).
    deflection_max, deflection_min : float
        |Delta| at onset and at re-stick (nan if open).
    v_max : float
        Peak plate velocity in the slip.
    slip_stress_ratio : float
        |sigma|/m averaged over the slip's samples in time (nan if open): the sigma_slip of
        Eq. 10.
    """

    onset: float
    end: float
    onset_stress_ratio: float
    deflection_max: float
    deflection_min: float
    v_max: float
    slip_stress_ratio: float

    @property
    def duration(self) -> float:
        return self.end - self.onset

    @property
    def complete(self) -> bool:
        return not math.isnan(self.end)


def _time_mean(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """Time average of y over [t0, t1] (trapezoid on the samples inside)."""
    inside = (t >= t0) & (t <= t1)
    if inside.sum() < 2:
        return math.nan
    return float(np.trapezoid(y[inside], t[inside]) / (t[inside][-1] - t[inside][0]))


def _crossing(t: np.ndarray, v: np.ndarray, i: int, level: float) -> float:
    """Time where v crosses ``level`` between samples i-1 and i (linear interpolation)."""
    if i == 0 or v[i] == v[i - 1]:
        return float(t[i])
    f = (level - v[i - 1]) / (v[i] - v[i - 1])
    return float(t[i - 1] + min(max(f, 0.0), 1.0) * (t[i] - t[i - 1]))


def slip_intervals(
    t: np.ndarray, V: np.ndarray, v_on: float, v_off: float | None = None, min_duration: float = 0.0
) -> list[tuple[int, int | None]]:
    """Sample index pairs (first sample with V >= v_on, first sample after with V < v_off).

    The second index is None for a slip still going at the end. Slips shorter than
    ``min_duration`` are dropped.
    """
    v_off = v_on if v_off is None else v_off
    raise_problems(
        [
            positive("v_on", v_on),
            positive("v_off", v_off),
            non_negative("min_duration", min_duration),
        ]
    )
    if v_off > v_on:
        raise_problems([f"v_off = {v_off!r} is above v_on = {v_on!r}; valid range (0, v_on]"])
    out = []
    slipping, start = False, 0
    for i in range(len(V)):
        if not slipping and V[i] >= v_on:
            slipping, start = True, i
        elif slipping and V[i] < v_off:
            slipping = False
            if t[i] - t[start] >= min_duration:
                out.append((start, i))
    if slipping:
        out.append((start, None))
    return out


def detect_slips(
    run: Run, v_on: float | None = None, v_off: float | None = None, min_duration: float = 0.0
) -> list[SlipEvent]:
    """The slip events of a run (thresholds default to the run's V_tr, else 1e-3)."""
    s = run.series
    m = float(run.parameters["m"])
    v_on = float(run.parameters.get("V_tr", 1e-3)) if v_on is None else v_on
    v_off = v_on if v_off is None else v_off
    events = []
    for start, stop in slip_intervals(s.t, s.V, v_on, v_off, min_duration):
        onset = _crossing(s.t, s.V, start, v_on)
        sigma_on = np.interp(onset, s.t, s.sigma)
        delta_on = np.interp(onset, s.t, s.Delta)
        if stop is None:
            end, delta_end, v_max = math.nan, math.nan, float(s.V[start:].max())
            slip_stress = math.nan
        else:
            end = _crossing(s.t, s.V, stop, v_off)
            delta_end = abs(float(np.interp(end, s.t, s.Delta)))
            v_max = float(s.V[start:stop].max())
            slip_stress = _time_mean(s.t, np.abs(s.sigma) / m, onset, end)
        events.append(
            SlipEvent(
                onset,
                end,
                abs(float(sigma_on)) / m,
                abs(float(delta_on)),
                delta_end,
                v_max,
                slip_stress,
            )
        )
    return events


def _mean(values) -> float:
    values = [v for v in values if not math.isnan(v)]
    return float(np.mean(values)) if values else math.nan


def _std(values) -> float:
    values = [v for v in values if not math.isnan(v)]
    return float(np.std(values, ddof=1)) if len(values) > 1 else math.nan


def slip_statistics(
    run: Run,
    *,
    v_on: float | None = None,
    v_off: float | None = None,
    min_duration: float = 0.0,
    skip: int = 1,
) -> dict:
    """Statistics of a run's slips, as one flat dict (the ``stickslip analyze`` output).

    ``regime`` is "stick-slip" if the plate re-sticks after its first slip, "sliding" if it
    never does, and "stuck" if it never slips. Means are over the slips after the first
    ``skip``; ``v_mean`` and ``stress_ratio_mean`` are time averages over whole cycles (from
    the first analysed onset to the last), or for sliding over the second half of the run.
    """
    s = run.series
    m = float(run.parameters["m"])
    events = detect_slips(run, v_on, v_off, min_duration)
    if not events:
        regime = "stuck"
    elif len(events) == 1 and not events[0].complete:
        regime = "sliding"
    else:
        regime = "stick-slip"
    used = events[skip:]
    complete = [e for e in used if e.complete]
    onsets = [e.onset for e in used]
    periods = np.diff(onsets)
    if regime == "sliding":
        t0, t1 = 0.5 * (s.t[0] + s.t[-1]), float(s.t[-1])
    elif len(onsets) >= 2:
        t0, t1 = onsets[0], onsets[-1]
    elif events and events[0].complete:
        t0, t1 = events[0].end, float(s.t[-1])
    else:
        t0, t1 = float(s.t[0]), float(s.t[-1])
    return {
        "model": run.model,
        "regime": regime,
        "n_slips": len(complete),
        "n_slips_total": len(events),
        "period_mean": _mean(periods),
        "period_std": _std(periods),
        "slip_duration_mean": _mean([e.duration for e in complete]),
        "slip_duration_std": _std([e.duration for e in complete]),
        "onset_stress_ratio_mean": _mean([e.onset_stress_ratio for e in used]),
        "deflection_max_mean": _mean([e.deflection_max for e in used]),
        "deflection_min_mean": _mean([e.deflection_min for e in complete]),
        "deflection_drop_mean": _mean([e.deflection_max - e.deflection_min for e in complete]),
        "v_max_mean": _mean([e.v_max for e in complete]),
        "v_mean": _time_mean(s.t, s.V, t0, t1),
        "stress_ratio_mean": _time_mean(s.t, np.abs(s.sigma) / m, t0, t1),
        "window": [t0, t1],
        "first_slip": asdict(events[0]) if events else None,
    }
