"""Per slip, what the plate rests on: how much of the layer's length moves with the plate, and
how many grains held it just before.

Both read an MD run's surface rows (:class:`~stickslip.core.runformat.Surface`, written by
:mod:`stickslip.orchestrate.surface`):

* :func:`slip_extent`: at the surface sample nearest each slip's peak plate velocity V_max,
  the fraction of the plate's length where the surface layer moves at more than ``share`` of
  the plate's velocity then (1: the whole layer is carried along at once; small: the slip
  runs over a part of the length while the rest of the surface stays behind);
* :func:`holding_grains`: over the last ``window`` time units before each slip's onset, the
  mean number of grains touching the plate, of those whose contacts with it are all stuck,
  and the participation number of the x forces on the plate (the grains that carry it;
  the paper's "held by only a few (30-40) grains in a stuck position").

A slip whose time is not covered by the surface rows (a run, or a segment of one, written
before they were sampled) gets NaN.
"""

from __future__ import annotations

import numpy as np

from stickslip.analysis.slips import SlipEvent, detect_slips
from stickslip.core.runformat import Run
from stickslip.core.validation import in_range, non_negative, positive, raise_problems

HOLDING = ("plate_grains", "plate_stuck", "participation")


def _sample_spacing(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if t.size > 1 else np.inf


def slip_extent(run: Run, events: list[SlipEvent], share: float = 0.5) -> np.ndarray:
    """Per event, the fraction of the length (of the x bins holding surface grains) whose
    surface layer moves faster than ``share`` times the plate's velocity at the sample
    nearest the slip's peak velocity; NaN where no sample lies within two sample spacings of
    the peak, or the run has no surface rows."""
    raise_problems([in_range("share", share, 0.0, 1.0)])
    out = np.full(len(events), np.nan)
    surface = run.surface
    if surface is None or surface.t.size == 0:
        return out
    t, V = run.series.t, run.series.V
    spacing = _sample_spacing(surface.t)
    for k, event in enumerate(events):
        end = event.end if np.isfinite(event.end) else t[-1]
        inside = np.flatnonzero((t >= event.onset) & (t <= end))
        if inside.size == 0:
            continue
        peak = inside[np.argmax(V[inside])]
        i = int(np.argmin(np.abs(surface.t - t[peak])))
        if abs(surface.t[i] - t[peak]) > 2 * spacing:
            continue
        row = surface.vx[i]
        present = np.isfinite(row)
        if present.any():
            out[k] = np.count_nonzero(row[present] > share * V[peak]) / present.sum()
    return out


def holding_grains(run: Run, events: list[SlipEvent], window: float = 1.0) -> dict[str, np.ndarray]:
    """Per event, the means over the surface samples in [onset - ``window``, onset) of the
    grains touching the plate, of those stuck to it, and of the participation number
    (:data:`HOLDING`); NaN where no sample lies there."""
    raise_problems([positive("window", window)])
    out = {name: np.full(len(events), np.nan) for name in HOLDING}
    surface = run.surface
    if surface is None:
        return out
    for k, event in enumerate(events):
        before = (surface.t >= event.onset - window) & (surface.t < event.onset)
        if before.any():
            for name in HOLDING:
                out[name][k] = float(np.mean(getattr(surface, name)[before]))
    return out


def surface_values(run: Run, *, skip: int = 1, **detection) -> dict[str, list[float]]:
    """Per complete event after the first ``skip`` (the events of the slip statistics
    :func:`stickslip.analysis.slips.event_values` gives of complete slips, ``deflection_drop``
    and ``v_max``, in their order; ``detection`` goes to
    :func:`~stickslip.analysis.slips.detect_slips`): the slip's extent along the layer and the
    grains that held the plate before it, with the slip's ``onset`` time."""
    raise_problems([non_negative("skip", skip)])
    events = [e for e in detect_slips(run, **detection)[skip:] if e.complete]
    held = holding_grains(run, events)
    return {
        "onset": [e.onset for e in events],
        "slip_extent": slip_extent(run, events).tolist(),
    } | {name: values.tolist() for name, values in held.items()}
