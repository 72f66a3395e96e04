"""Several runs side by side, with relative differences and the paper's values."""

import numpy as np
import pytest

from stickslip.analysis.compare import compare_runs, format_table
from stickslip.analysis.report import convergence_table, with_events
from stickslip.analysis.slips import detect_slips, slip_statistics
from stickslip.core.runformat import Run, Series


def _pulse_run(period, peak, V0=0.01, cycles=10):
    t = np.linspace(0, cycles * period, 20000 * cycles + 1)
    V = np.where(np.mod(t, period) < 8.0, peak * np.sin(np.pi * np.mod(t, period) / 8.0), 0.0)
    Delta = np.ones_like(t)
    series = Series(t=t, x=V0 * t - Delta, V=V, sigma=-6.4 * Delta, F=2.7 * Delta, Delta=Delta)
    return Run(
        model="pde", parameters={"m": 20.0, "kappa": 2.7, "V0": V0, "V_tr": 1e-3}, series=series
    )


def test_side_by_side_with_relative_differences_and_the_paper():
    rows = {
        r["statistic"]: r for r in compare_runs([_pulse_run(100.0, 0.1), _pulse_run(110.0, 0.12)])
    }
    period = rows["period_mean"]
    assert period["values"] == pytest.approx([100.0, 110.0], rel=1e-6)
    assert period["relative_difference"] == pytest.approx([0.0, 0.1], abs=1e-6)
    assert rows["v_max_mean"]["relative_difference"][1] == pytest.approx(0.2, rel=1e-3)
    assert rows["regime"]["values"] == ["stick-slip", "stick-slip"]
    assert rows["onset_stress_ratio_mean"]["paper"].startswith("0.32")
    assert rows["slip_duration_mean"]["paper"].startswith("~8")
    assert "1.85" in rows["deflection_min_mean"]["paper"]
    table = format_table(list(rows.values()), ["a.h5", "b.h5"])
    assert "| period_mean | 100 +- " in table and "(+10.0 %)" in table


def test_each_mean_over_events_shows_its_events_and_verdict(rng):
    """Ten cycles, the first skipped: nine slips, eight periods. Jittered periods make the
    standard error finite; the time averages (v_mean) have no event count."""
    rows = {r["statistic"]: r for r in compare_runs([_pulse_run(100.0, 0.1), _jittered(rng)])}
    period = rows["period_mean"]
    assert period["n"] == [8, 8] and period["verdict"] == ["converged", "converged"]
    assert rows["slip_duration_mean"]["n"] == [9, 9]
    assert period["sem"][1] > 0
    assert rows["v_mean"]["n"] is None and rows["v_mean"]["verdict"] is None
    table = format_table(list(rows.values()), ["a.h5", "b.h5"])
    assert "[n = 8, converged]" in table
    few = {r["statistic"]: r for r in compare_runs([_pulse_run(100.0, 0.1, cycles=5)])}
    assert few["period_mean"]["n"] == [3] and few["period_mean"]["verdict"] == ["too few events"]


def _jittered(rng, V0=0.01):
    """Pulses of 8 time units at onsets 100 k + a jitter of up to 5."""
    onsets = 100.0 * np.arange(10) + rng.uniform(0.0, 5.0, 10)
    t = np.linspace(0, 1000.0, 200001)
    V = np.zeros_like(t)
    for t0 in onsets:
        inside = (t >= t0) & (t < t0 + 8.0)
        V[inside] = 0.1 * np.sin(np.pi * (t[inside] - t0) / 8.0)
    Delta = np.ones_like(t)
    series = Series(t=t, x=V0 * t - Delta, V=V, sigma=-6.4 * Delta, F=2.7 * Delta, Delta=Delta)
    return Run(
        model="md", parameters={"m": 20.0, "kappa": 2.7, "V0": V0, "V_tr": 1e-3}, series=series
    )


def test_the_report_shows_the_slips_behind_each_md_mean(rng):
    run = _jittered(rng)
    stats = slip_statistics(run)
    periods = np.diff([e.onset for e in detect_slips(run)[1:]])
    c = stats["convergence"]["statistics"]["period"]
    assert with_events(stats, "period").endswith("(8 slips, converged)")
    table = convergence_table("MD", stats)
    assert table.count("<tr>") == 1 + len(stats["convergence"]["statistics"])
    # the period row: mean, slips, and the running mean of the first 4 of 8 periods
    row = next(r for r in table.split("<tr>") if r.startswith("<td>period</td>"))
    assert f"<td>{c['mean']:.4g} +- " in row and "<td>8</td>" in row
    assert f"<td>{np.mean(periods[:4]):.4g}</td>" in row
