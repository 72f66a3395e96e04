"""Runs taken together (analysis/ensemble.py): segments joined into one run, and the events of
independent runs pooled."""

import numpy as np
import pytest

from stickslip.analysis.ensemble import join_segments, pooled_statistics
from stickslip.analysis.slips import event_values
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.reduced import run_reduced
from stickslip.core.runformat import Series, Surface


def _split(run, at: float):
    """The run cut at time ``at`` into two segments as --from-state makes them (the second
    starting at t = 0, x = 0, with the first's last sample repeated)."""
    s = run.series
    k = int(np.searchsorted(s.t, at))
    first = type(run)(**{**run.__dict__})
    second = type(run)(**{**run.__dict__})
    first.series = Series(
        t=s.t[: k + 1],
        x=s.x[: k + 1],
        V=s.V[: k + 1],
        sigma=s.sigma[: k + 1],
        F=s.F[: k + 1],
        Delta=s.Delta[: k + 1],
        extra={n: v[: k + 1] for n, v in s.extra.items()},
    )
    second.series = Series(
        t=s.t[k:] - s.t[k],
        x=s.x[k:] - s.x[k],
        V=s.V[k:],
        sigma=s.sigma[k:],
        F=s.F[k:],
        Delta=s.Delta[k:],
        extra={n: v[k:] for n, v in s.extra.items()},
    )
    return first, second


def test_joined_segments_are_the_run_they_were_cut_from():
    run = run_reduced(ContinuumParameters(V0=0.03), Noise(rate=1e-4), t_end=400.0)
    joined = join_segments(list(_split(run, 211.0)))
    for name in ("t", "x", "V", "sigma", "F", "Delta"):
        np.testing.assert_allclose(
            getattr(joined.series, name), getattr(run.series, name), rtol=0, atol=1e-12
        )
    assert joined.parameters["t_end"] == pytest.approx(run.series.t[-1])
    assert event_values(joined) == event_values(run)


def test_pooled_events_are_the_events_of_every_run():
    runs = [
        run_reduced(ContinuumParameters(V0=V0), Noise(rate=1e-4), t_end=500.0)
        for V0 in (0.02, 0.03)
    ]
    pooled = pooled_statistics(runs)
    each = [event_values(run)["period"] for run in runs]
    values = np.concatenate(each)
    assert pooled["period"]["n"] == values.size and pooled["period"]["n_per_run"] == [
        len(v) for v in each
    ]
    assert pooled["period"]["mean"] == pytest.approx(values.mean())
    assert pooled["period"]["sem"] == pytest.approx(values.std(ddof=1) / np.sqrt(values.size))


def test_joined_segments_keep_the_surface_rows_of_the_segments_that_have_them():
    run = run_reduced(ContinuumParameters(V0=0.03), Noise(rate=1e-4), t_end=30.0)
    first, second = _split(run, 10.0)
    third = type(run)(**{**second.__dict__})

    def rows(t):
        n = len(t)
        return Surface(
            x=np.array([1.0, 3.0]),
            t=t,
            vx=np.zeros((n, 2)),
            plate_grains=np.full(n, 5),
            plate_stuck=np.arange(n),
            force=np.zeros(n),
            participation=np.ones(n),
            depth=2.0,
        )

    first.surface, third.surface = rows(np.array([0.5, 1.0])), rows(np.array([0.5]))
    joined = join_segments([first, second, third])  # the middle segment has no rows
    t_first, t_second = first.series.t[-1], second.series.t[-1]
    assert joined.surface.t == pytest.approx([0.5, 1.0, t_first + t_second + 0.5])
    assert joined.surface.plate_stuck.tolist() == [0, 1, 0]
    assert join_segments([second]).surface is None
