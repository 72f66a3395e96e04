"""Pairs of slips from shared states: the next slip of the reference and of a branch.

A branch point is the end of a reference segment (:mod:`stickslip.campaigns.branched`):
both the reference chain's later segments and the branch start there from one state, with
t = 0 at the point. Each side's *next slip* is its first complete slip that began at least
``after`` past the point (a slip under way at the point is not the next one: both sides
only finish it). From the pair come the slips' values, and the time from the point to the
next onset, the *wait*, which stands for the period (one slip per side, no period).

Both sides are read up to the same ``horizon`` after the point (the longest a branch may run):
a slip counts only if it is over by then. Were the reference read further than the branch, a
long slip would count on the reference's side and leave the pair out on the branch's (biasing
the branch's slips short); read alike, the two sides are exchangeable when the knob changes
nothing. A pair is kept only when both sides have their next slip, and when no earlier branch
point of the same chain already paired the same reference slip (two points in one stick share
the reference's slip: their pairs would not be independent).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from stickslip.analysis.slips import SlipEvent, detect_slips
from stickslip.core.runformat import Run, Series

AFTER = 0.5
"""How long after the branch point a slip must begin to be the next one [sqrt(d_p/g)]."""

PAIRED = (
    "wait",
    "slip_duration",
    "onset_stress_ratio",
    "deflection_drop",
    "deflection_after_slip",
    "V_m",
)
"""The values of a slip that a pair compares, as the observables' names
(:mod:`stickslip.analysis.observables`), ``wait`` for the period."""

TESTED_AS = {name: name for name in PAIRED} | {"wait": "period"}
"""The observable each paired value is judged as (its tolerance, the question it answers)."""


def until(run: Run, t_end: float) -> Run:
    """``run``'s series up to ``t_end`` (its profiles and surface rows left out)."""
    s = run.series
    keep = s.t <= t_end
    fields = {f.name: getattr(s, f.name) for f in dataclasses.fields(Series)}
    cut = {k: (v[keep] if isinstance(v, np.ndarray) else v) for k, v in fields.items()}
    cut["extra"] = {k: v[keep] for k, v in s.extra.items()}
    return dataclasses.replace(run, series=Series(**cut), profiles=None, surface=None)


def first_slip_after(
    run: Run, after: float = AFTER, horizon: float | None = None, **detection
) -> SlipEvent | None:
    """The first complete slip of ``run`` that began at ``t >= t[0] + after`` and, with a
    ``horizon``, was over by ``t[0] + horizon`` (the run read up to there: :func:`until`);
    None if it has none. ``detection`` goes to
    :func:`~stickslip.analysis.slips.detect_slips`."""
    if horizon is not None:
        run = until(run, float(run.series.t[0]) + horizon)
    start = float(run.series.t[0]) + after
    for event in detect_slips(run, **detection):
        if event.onset >= start:
            return event if event.complete else None
    return None


def slip_values(event: SlipEvent, t_point: float = 0.0) -> dict[str, float]:
    """The :data:`PAIRED` values of one slip, its wait counted from ``t_point``."""
    return {
        "wait": event.onset - t_point,
        "slip_duration": event.duration,
        "onset_stress_ratio": event.onset_stress_ratio,
        "deflection_drop": event.deflection_drop,
        "deflection_after_slip": event.deflection_min,
        "V_m": event.v_max,
    }


def pairs(
    points: list[tuple[Run | None, Run | None]],
    spacing: float,
    horizon: float,
    after: float = AFTER,
    **detection,
) -> tuple[list[dict[str, float]], list[dict[str, float]], list[int]]:
    """Pair the next slips of one chain's branch points, in the chain's order.

    Parameters
    ----------
    points : list of (reference, branch)
        Per branch point, the reference's run from the point on (its later segments joined,
        :func:`~stickslip.analysis.ensemble.join_segments`) and the branch's, both with t = 0
        at the point; ``None`` for a side not run yet.
    spacing : float
        The chain time between branch points (the reference's segment length).
    horizon : float
        How far after the point both sides are read (:func:`first_slip_after`).

    Returns
    -------
    reference, branch : list of dict
        The paired slips' :func:`slip_values`, one per kept pair, in the same order.
    kept : list of int
        The branch points they come from.
    """
    reference, branched, kept = [], [], []
    last_end = -math.inf  # the last paired reference slip's end, on the chain's clock
    for index, (ref_run, branch_run) in enumerate(points):
        if ref_run is None or branch_run is None:
            continue
        clock = index * spacing
        ref = first_slip_after(ref_run, after, horizon, **detection)
        other = first_slip_after(branch_run, after, horizon, **detection)
        if ref is not None and other is not None and clock + ref.onset > last_end:
            reference.append(slip_values(ref))
            branched.append(slip_values(other))
            kept.append(index)
            last_end = clock + ref.end
    return reference, branched, kept


def recorded_looks(record: Mapping) -> list[int]:
    """The pairs at which a branched study's verdicts were recorded: ``looks`` of its
    ``record`` (:func:`stickslip.campaigns.branched.study_table`'s); a record from before
    looks were kept counts as one look, at its own pairs."""
    if "looks" in record:
        return [int(n) for n in record["looks"]]
    return [sum(len(m["reference"]) for m in record["members"].values())]
