"""Slip events and their statistics, from any run file's time series.

Events come from one of two detectors (:mod:`stickslip.analysis.detection`), chosen by ``method``:

* ``"velocity"`` (default): the plate velocity rises to ``v_on`` and falls below ``v_off``.
  For the continuum models both default to the model's V_tr, so an event is exactly a slip
  phase; for MD (noisy) use hysteresis, e.g. ``v_on = 0.02, v_off = 0.005``.
* ``"force"``: the spring force falls by at least ``force_drop`` (default 0.01 m, i.e. a
  stress-ratio drop of 0.01) from its running maximum.

``smooth`` (a time window) averages the detector's signal first. Velocity crossings are
interpolated linearly between samples, and the stresses and deflections at onset and end are
taken at those times.

The chatter rule: two consecutive events are one unless the plate rests between them,
moving slower than ``v_on`` either way, for at least ``merge_gap``. By default ``merge_gap``
is ``MERGE_GAP_PERIODS`` (1 %) of the spring period 2 pi sqrt(m/kappa) (Eq. 10's omega): a
stick that short reloads the spring by almost nothing, so it is no stick. It covers the
continuum models' chatter at a slow onset, where the plate creeps at V close to V_tr and the
noise carries V across it several times within a few hundredths of a time unit, and a plate
that swings back on a fluid layer between two forward swings (a gap of backward motion, no
rest). The run's end counts as the next onset: an event after which the plate has not rested
for ``merge_gap`` by then lasts to the end. ``min_duration`` then drops events shorter than
that (the one the run ends in is kept).

The regime (:func:`slip_statistics`) is "stuck" without events, "stick-slip" if the plate
re-sticks after its first slip, and, for one event that lasts to the end of the run,
"sliding" or "oscillating sliding": the latter when the plate velocity's relative
fluctuation over the sliding window (its RMS deviation from its time mean, over the mean)
exceeds ``oscillation_threshold`` (default ``OSCILLATION_THRESHOLD`` = 0.5, a sinusoid of
amplitude 0.71 times its mean: swings that nearly stop the plate; docs/cli.md gives the
measured fluctuations it separates).

Statistics leave out the first ``skip`` events (default 1: the spring starts unloaded, so
the first slip starts from a longer loading than the rest).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from stickslip.analysis.detection import (
    drop_short,
    force_drop_intervals,
    hysteresis_intervals,
    merge_close,
    smooth,
    time_below,
)
from stickslip.analysis.statistics import CONVERGENCE_RULE, convergence, summarize
from stickslip.core.runformat import Run
from stickslip.core.validation import non_negative, one_of, positive, raise_problems

METHODS = ("velocity", "force")
REGIMES = ("stuck", "stick-slip", "sliding", "oscillating sliding")
SLIDING_REGIMES = ("sliding", "oscillating sliding")
SURFACE_DEPTH = 1.0
"""Depth [d_p] of the near-surface layer whose rho the slip precursor follows: the MD's top
depth bin at its default ``bin_width``, over which a continuum run's grid is averaged, so
that the precursor means the same in both (:func:`surface_rho`)."""
"""The regimes of a plate that never re-sticks after its first slip."""
MERGE_GAP_PERIODS = 0.01
"""Default chatter gap as a fraction of the spring period 2 pi sqrt(m/kappa)."""
OSCILLATION_THRESHOLD = 0.5
"""Default relative velocity fluctuation above which sliding is "oscillating sliding"."""


@dataclass(frozen=True)
class SlipEvent:
    """One slip.

    Attributes
    ----------
    onset, end : float
        Start and end times (``end`` is nan if the run ends in the slip).
    onset_stress_ratio : float
        |sigma|/m at onset, i.e. delta(0).
    deflection_max, deflection_min : float
        |Delta| at onset and at the end.
    v_max : float
        Peak plate velocity in the slip.
    slip_stress_ratio : float
        |sigma|/m averaged over the slip in time: the sigma_slip of Eq. 10.
    stress_drop_ratio : float
        (|sigma| at onset - |sigma| at the end)/m.
    force_drop : float
        Spring force at onset minus at the end (per unit length), kappa times the
        deflection drop.
    recurrence : float
        Time since the previous event's onset (nan for the first).
    dilation : float
        Largest rise of the plate above its height at onset during the slip (MD runs, which
        record ``plate_height``; nan otherwise).
    precursor_lead : float
        How long before onset the near-surface rho (the top :data:`SURFACE_DEPTH` of the
        layer, :func:`surface_rho`) left its stuck value by more than ``precursor_drop`` for
        good (nan without profiles; 0 if it did not).
    """

    onset: float
    end: float
    onset_stress_ratio: float
    deflection_max: float
    deflection_min: float
    v_max: float
    slip_stress_ratio: float
    stress_drop_ratio: float
    force_drop: float
    recurrence: float
    dilation: float
    precursor_lead: float

    @property
    def duration(self) -> float:
        return self.end - self.onset

    @property
    def deflection_drop(self) -> float:
        """|Delta| at onset minus at the end: how far the spring relaxed in the slip."""
        return self.deflection_max - self.deflection_min

    @property
    def complete(self) -> bool:
        return not math.isnan(self.end)


def _time_mean(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """Time average of y over [t0, t1] (trapezoid on the samples inside)."""
    inside = (t >= t0) & (t <= t1)
    if inside.sum() < 2:
        return math.nan
    return float(np.trapezoid(y[inside], t[inside]) / (t[inside][-1] - t[inside][0]))


def velocity_fluctuation(t: np.ndarray, V: np.ndarray, t0: float, t1: float) -> float:
    """Relative fluctuation of V over [t0, t1]: its RMS deviation from its time mean, over
    that mean (time averages by the trapezoid rule on the samples inside; nan with fewer
    than two, or a mean that is not positive)."""
    mean = _time_mean(t, V, t0, t1)
    if not mean > 0:
        return math.nan
    return math.sqrt(_time_mean(t, (V - mean) ** 2, t0, t1)) / mean


def _crossing(t: np.ndarray, v: np.ndarray, i: int, level: float) -> float:
    """Time where v crosses ``level`` between samples i-1 and i (linear interpolation)."""
    if i == 0 or v[i] == v[i - 1]:
        return float(t[i])
    f = (level - v[i - 1]) / (v[i] - v[i - 1])
    return float(t[i - 1] + min(max(f, 0.0), 1.0) * (t[i] - t[i - 1]))


def surface_rho(run: Run, depth: float = SURFACE_DEPTH) -> np.ndarray | None:
    """rho of the top ``depth`` of the layer at each profile (None without profiles): the
    mean of an MD run's depth bins within it (at least the top one), the trapezoid mean of a
    continuum run's grid rows over it (its top row where the grid has one row there)."""
    prof = run.profiles
    if prof is None:
        return None
    rho = prof.rho.astype(float)
    if "bin_width" in run.parameters:
        rows = max(1, int(round(depth / float(run.parameters["bin_width"]))))
        return rho[:, :rows].mean(axis=1)
    below = -np.asarray(prof.y, dtype=float)  # depth under the plate, from 0 down
    inside = below <= depth * (1.0 + 1e-9)
    if inside.sum() < 2:
        return rho[:, 0]
    span = below[inside][-1] - below[inside][0]
    return np.trapezoid(rho[:, inside], below[inside], axis=1) / span


def precursor_lead(
    t: np.ndarray, surface: np.ndarray, onset: float, since: float, drop: float
) -> float:
    """Time before ``onset`` at which the near-surface rho (``surface`` at the profile times
    ``t``, :func:`surface_rho`) left its stuck value.

    The stuck value is the median of it over the first half of the stick [since, onset];
    the lead time runs from the last profile before onset at which it was still within
    ``drop`` of that.
    """
    inside = (t >= since) & (t <= onset)
    t, rho = t[inside], surface[inside]
    if t.size < 4:
        return math.nan
    stuck = float(np.median(rho[t <= 0.5 * (since + onset)]))
    within = np.flatnonzero(rho >= stuck - drop)
    if within.size == 0:
        return onset - float(t[0])
    return max(0.0, onset - float(t[within[-1]]))


def _intervals(run: Run, method: str, v_on: float, v_off: float, window: float, force_drop: float):
    s = run.series
    if method == "force":
        return force_drop_intervals(s.t, smooth(s.t, s.F, window), force_drop), None
    signal = smooth(s.t, s.V, window)
    return hysteresis_intervals(s.t, signal, v_on, v_off), signal


def default_merge_gap(run: Run) -> float:
    """The default ``merge_gap``: ``MERGE_GAP_PERIODS`` of the spring period
    2 pi sqrt(m/kappa) (0, no merging, for a run whose parameters have no kappa)."""
    kappa = run.parameters.get("kappa")
    if kappa is None:
        return 0.0
    return MERGE_GAP_PERIODS * 2.0 * math.pi * math.sqrt(float(run.parameters["m"]) / kappa)


def detect_slips(
    run: Run,
    *,
    method: str = "velocity",
    v_on: float | None = None,
    v_off: float | None = None,
    min_duration: float = 0.0,
    smooth_window: float = 0.0,
    force_drop: float | None = None,
    precursor_drop: float = 0.01,
    merge_gap: float | None = None,
) -> list[SlipEvent]:
    """The slip events of a run (see the module docstring for the methods and the chatter
    rule).

    Thresholds default to the run's V_tr (else 1e-3) for ``v_on``, the run's V_tr_off (MD
    runs store one; else ``v_on``, and never above it) for ``v_off``, 0.01 m for
    ``force_drop``. Events between which the plate rests (|V| < v_on) for less than
    ``merge_gap`` (default :func:`default_merge_gap`; 0 merges none) are one; then those
    shorter than ``min_duration`` are dropped.
    """
    s = run.series
    m = float(run.parameters["m"])
    v_on = float(run.parameters.get("V_tr", 1e-3)) if v_on is None else v_on
    if v_off is None:
        v_off = min(float(run.parameters.get("V_tr_off", v_on)), v_on)
    force_drop = 0.01 * m if force_drop is None else force_drop
    merge_gap = default_merge_gap(run) if merge_gap is None else merge_gap
    raise_problems(
        [
            one_of("method", method, METHODS),
            positive("v_on", v_on),
            positive("v_off", v_off),
            positive("force_drop", force_drop),
            non_negative("precursor_drop", precursor_drop),
            non_negative("min_duration", min_duration),
            non_negative("smooth_window", smooth_window),
            non_negative("merge_gap", merge_gap),
        ]
    )
    if v_off > v_on:
        raise_problems([f"v_off = {v_off!r} is above v_on = {v_on!r}; valid range (0, v_on]"])
    intervals, velocity = _intervals(run, method, v_on, v_off, smooth_window, force_drop)
    surface = surface_rho(run)
    if velocity is not None:
        onsets = [_crossing(s.t, velocity, start, v_on) for start, _ in intervals]
        ends = [math.nan if b is None else _crossing(s.t, velocity, b, v_off) for _, b in intervals]
    else:
        onsets = [float(s.t[start]) for start, _ in intervals]
        ends = [math.nan if b is None else float(s.t[b - 1]) for _, b in intervals]
    speed = np.abs(smooth(s.t, s.V, smooth_window) if velocity is None else velocity)
    rests = [
        time_below(s.t[b - 1 : a + 1], speed[b - 1 : a + 1], v_on, end, onset)
        for (_, b), end, (a, _), onset in zip(
            intervals[:-1], ends[:-1], intervals[1:], onsets[1:], strict=True
        )
    ]
    merged = merge_close(intervals, onsets, ends, rests, merge_gap)
    if merged and merged[-1][1] is not None:  # the run's end counts as the next onset
        a, b, onset, end = merged[-1]
        after = time_below(s.t[b - 1 :], speed[b - 1 :], v_on, end, float(s.t[-1]))
        if after < merge_gap:
            merged[-1] = (a, None, onset, math.nan)
    height = s.extra.get("plate_height")
    events: list[SlipEvent] = []
    for start, stop, onset, end in drop_short(s.t, merged, min_duration):
        last = len(s.t) if stop is None else stop
        at_onset = {k: float(np.interp(onset, s.t, getattr(s, k))) for k in ("sigma", "Delta", "F")}
        if stop is None:
            at_end = dict.fromkeys(("sigma", "Delta", "F"), math.nan)
        else:
            at_end = {k: float(np.interp(end, s.t, getattr(s, k))) for k in ("sigma", "Delta", "F")}
        dilation = math.nan
        if height is not None:
            dilation = float(height[start:last].max() - np.interp(onset, s.t, height))
        previous = events[-1] if events else None
        since = float(s.t[0]) if previous is None or not previous.complete else previous.end
        events.append(
            SlipEvent(
                onset=onset,
                end=end,
                onset_stress_ratio=abs(at_onset["sigma"]) / m,
                deflection_max=abs(at_onset["Delta"]),
                deflection_min=abs(at_end["Delta"]),
                v_max=float(s.V[start:last].max()),
                slip_stress_ratio=(
                    math.nan if stop is None else _time_mean(s.t, np.abs(s.sigma) / m, onset, end)
                ),
                stress_drop_ratio=(abs(at_onset["sigma"]) - abs(at_end["sigma"])) / m,
                force_drop=at_onset["F"] - at_end["F"],
                recurrence=math.nan if previous is None else onset - previous.onset,
                dilation=dilation,
                precursor_lead=(
                    math.nan
                    if surface is None
                    else precursor_lead(run.profiles.t, surface, onset, since, precursor_drop)
                ),
            )
        )
    return events


def per_event_values(events: list[SlipEvent]) -> dict[str, list[float]]:
    """Each event statistic's values over ``events``: ``period`` (between onsets),
    ``slip_duration``, ``deflection_min``, ``deflection_drop``, ``stress_drop_ratio``,
    ``v_max`` and ``dilation`` of the complete ones, ``onset_stress_ratio``,
    ``deflection_max`` and ``precursor_lead`` of all."""
    complete = [e for e in events if e.complete]
    return {
        "period": list(np.diff([e.onset for e in events])),
        "slip_duration": [e.duration for e in complete],
        "onset_stress_ratio": [e.onset_stress_ratio for e in events],
        "deflection_max": [e.deflection_max for e in events],
        "deflection_min": [e.deflection_min for e in complete],
        "deflection_drop": [e.deflection_drop for e in complete],
        "stress_drop_ratio": [e.stress_drop_ratio for e in complete],
        "v_max": [e.v_max for e in complete],
        "dilation": [e.dilation for e in complete],
        "precursor_lead": [e.precursor_lead for e in events],
    }


def event_values(run: Run, *, skip: int = 1, **detection) -> dict[str, list[float]]:
    """The run's per-event statistics (:func:`per_event_values`) over its events after the
    first ``skip``; ``detection`` goes to :func:`detect_slips`."""
    raise_problems([non_negative("skip", skip)])
    return per_event_values(detect_slips(run, **detection)[skip:])


def slip_statistics(
    run: Run,
    *,
    skip: int = 1,
    oscillation_threshold: float = OSCILLATION_THRESHOLD,
    **detection,
) -> dict:
    """Statistics of a run's slips, as one flat dict (the ``stickslip analyze`` output).

    ``regime`` is one of ``REGIMES`` (see the module docstring): "stuck" if the plate never
    slips, "stick-slip" if it re-sticks after its first slip, else "sliding", or
    "oscillating sliding" where ``v_fluctuation`` (:func:`velocity_fluctuation` of the plate
    velocity, smoothed as for detection, over the sliding window) exceeds
    ``oscillation_threshold``. Means (with standard errors ``*_sem``) are over the events
    after the first ``skip``; ``v_mean``, ``v_fluctuation`` and ``stress_ratio_mean`` are
    time averages over whole cycles (from the first analysed onset to the last), or for
    sliding over the second half of the run after the onset. ``*_n`` is the number of
    events behind each mean, and ``convergence`` how each mean settles as events are added
    (:func:`stickslip.analysis.statistics.convergence`). ``detection`` goes to :func:`detect_slips`.
    """
    raise_problems(
        [non_negative("skip", skip), positive("oscillation_threshold", oscillation_threshold)]
    )
    s = run.series
    m = float(run.parameters["m"])
    events = detect_slips(run, **detection)
    velocity = smooth(s.t, s.V, detection.get("smooth_window", 0.0))
    sliding = len(events) == 1 and not events[0].complete
    used = events[skip:]
    complete = [e for e in used if e.complete]
    onsets = [e.onset for e in used]
    if sliding:
        t0, t1 = max(0.5 * (s.t[0] + s.t[-1]), events[0].onset), float(s.t[-1])
    elif len(onsets) >= 2:
        t0, t1 = onsets[0], onsets[-1]
    elif events and events[0].complete:
        t0, t1 = events[0].end, float(s.t[-1])
    else:
        t0, t1 = float(s.t[0]), float(s.t[-1])
    fluctuation = velocity_fluctuation(s.t, velocity, t0, t1)
    if not events:
        regime = "stuck"
    elif not sliding:
        regime = "stick-slip"
    elif fluctuation > oscillation_threshold:
        regime = "oscillating sliding"
    else:
        regime = "sliding"
    per_event = per_event_values(used)
    out = {
        "model": run.model,
        "regime": regime,
        "n_slips": len(complete),
        "n_slips_total": len(events),
    }
    for name, values in per_event.items():
        summary = summarize(values)
        out[f"{name}_mean"] = summary.mean
        out[f"{name}_sem"] = summary.sem
        out[f"{name}_n"] = summary.n
        if name in ("period", "slip_duration"):
            out[f"{name}_std"] = summary.std
    out["v_mean"] = _time_mean(s.t, s.V, t0, t1)
    out["v_fluctuation"] = fluctuation
    out["stress_ratio_mean"] = _time_mean(s.t, np.abs(s.sigma) / m, t0, t1)
    out["window"] = [t0, t1]
    out["first_slip"] = asdict(events[0]) if events else None
    out["convergence"] = {
        "rule": CONVERGENCE_RULE,
        "statistics": {name: asdict(convergence(values)) for name, values in per_event.items()},
    }
    return out
