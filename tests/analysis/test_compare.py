"""Several runs side by side, with relative differences and the paper's values."""

import numpy as np
import pytest

from analysis.compare import compare_runs, format_table
from stickslip.runformat import Run, Series


def _pulse_run(period, peak, V0=0.01):
    t = np.linspace(0, 10 * period, 200001)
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
