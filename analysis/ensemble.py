"""Slip statistics of several runs together: segments of one run joined into one, and the
events of independent runs (an ensemble of packings, :mod:`stickslip.campaigns.ensemble`)
pooled into one mean and standard error per statistic."""

from __future__ import annotations

import math

import numpy as np

from stickslip.analysis.slips import event_values
from stickslip.analysis.statistics import summarize
from stickslip.core.runformat import Profiles, Run, Series, Surface


def join_segments(segments: list[Run]) -> Run:
    """One run from consecutive segments, each started from the one before's final state
    (``stickslip md --from-state``): times and plate positions go on from the segment
    before (each segment starts at t = 0, x = 0); the deflection carries over by itself.
    The first sample of each later segment repeats the last of the one before and is
    dropped. Parameters and attributes are the first segment's, with ``t_end`` the total.
    The surface rows (:class:`~stickslip.core.runformat.Surface`) are those of the segments
    that have them, on the joined time axis (a gap where a segment has none).
    """
    if not segments:
        raise ValueError("join_segments needs at least one segment")
    first = segments[0]
    columns = {name: [getattr(first.series, name)] for name in ("t", "x", "V", "sigma", "F")}
    columns["Delta"] = [first.series.Delta]
    extra = {name: [values] for name, values in first.series.extra.items()}
    t_off, x_off = float(first.series.t[-1]), float(first.series.x[-1])
    prof = first.profiles
    prof_t = [prof.t] if prof is not None else []
    rho = [prof.rho] if prof is not None else []
    v = [prof.v] if prof is not None else []
    counts = [prof.mobilisation] if prof is not None else []
    surfaces = [(0.0, first.surface)]
    for seg in segments[1:]:
        surfaces.append((t_off, seg.surface))
        s = seg.series
        columns["t"].append(s.t[1:] + t_off)
        columns["x"].append(s.x[1:] + x_off)
        for name in ("V", "sigma", "F", "Delta"):
            columns[name].append(getattr(s, name)[1:])
        for name in extra:
            extra[name].append(s.extra[name][1:])
        if prof is not None and seg.profiles is not None:
            prof_t.append(seg.profiles.t + t_off)
            rho.append(seg.profiles.rho)
            v.append(seg.profiles.v)
            counts.append(seg.profiles.mobilisation)
        t_off += float(s.t[-1])
        x_off += float(s.x[-1])
    series = Series(
        **{name: np.concatenate(parts) for name, parts in columns.items()},
        extra={name: np.concatenate(parts) for name, parts in extra.items()},
    )
    profiles = None
    if prof is not None:
        joined = None if any(c is None for c in counts) else np.concatenate(counts)
        profiles = Profiles(
            y=prof.y,
            t=np.concatenate(prof_t),
            rho=np.concatenate(rho),
            v=np.concatenate(v),
            mobilisation=joined,
        )
    return Run(
        model=first.model,
        parameters={**first.parameters, "t_end": t_off},
        series=series,
        profiles=profiles,
        seed=first.seed,
        wall_time_s=float(sum(seg.wall_time_s for seg in segments)),
        complete=all(seg.complete for seg in segments),
        attrs={**first.attrs, "segments": len(segments)},
        surface=_joined_surface(surfaces),
    )


def _joined_surface(parts: list[tuple[float, Surface | None]]) -> Surface | None:
    """The surface rows of (time offset, surface) parts, on the joined time axis."""
    kept = [(offset, s) for offset, s in parts if s is not None]
    if not kept:
        return None
    first = kept[0][1]
    joined = {
        name: np.concatenate([getattr(s, name) for _, s in kept])
        for name in ("vx", "plate_grains", "plate_stuck", "force", "participation")
    }
    t = np.concatenate([s.t + offset for offset, s in kept])
    return Surface(x=first.x, t=t, depth=first.depth, **joined)


def pooled_event_values(runs: list[Run], *, skip: int = 1, **detection) -> dict[str, list]:
    """Each event statistic's values over the events of all ``runs`` (each run's first
    ``skip`` events left out)."""
    per_run = [event_values(run, skip=skip, **detection) for run in runs]
    return {name: [x for v in per_run for x in v[name]] for name in (per_run[0] if per_run else ())}


def pooled_statistics(runs: list[Run], *, skip: int = 1, **detection) -> dict[str, dict]:
    """For each event statistic (``period``, ``slip_duration``, ...), the mean, standard
    error, standard deviation and number of the events of all ``runs`` together, each run's
    first ``skip`` events left out (independent runs: the standard error of the pooled
    mean is the pooled standard deviation over the square root of the number of events),
    with the count per run."""
    per_run = [event_values(run, skip=skip, **detection) for run in runs]
    out = {}
    for name in per_run[0] if per_run else ():
        values = [x for values in per_run for x in values[name] if math.isfinite(x)]
        s = summarize(values)
        out[name] = {
            "mean": s.mean,
            "sem": s.sem,
            "std": s.std,
            "n": s.n,
            "n_per_run": [sum(math.isfinite(x) for x in v[name]) for v in per_run],
        }
    return out
