"""The figure panels draw the runs' own data, with labelled units; the report's table."""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from stickslip.analysis.figures import panels
from stickslip.analysis.figures.diagram import OFFSET, boundary_lines, diagram_figure, regime_points
from stickslip.analysis.figures.finite_size import finite_size_figure, survival
from stickslip.analysis.report import coexistence_window, joined_sweeps
from stickslip.analysis.slips import detect_slips, slip_statistics
from stickslip.campaigns.sweep import SweepSpec, run_sweep
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import run_pde
from stickslip.continuum.sliding import steady_sliding

P = ContinuumParameters(kappa=10.0)


@pytest.fixture(scope="module")
def stick_slip():
    return run_pde(P, Noise(rate=1e-4), t_end=112.0)


def test_profiles_panel(tmp_path):
    p = ContinuumParameters(V0=0.2)
    s = steady_sliding(p)
    run = run_pde(
        p,
        Noise(rate=1e-4),
        t_end=5.0,
        initial={"rho": s.rho, "Delta": -s.sigma / p.kappa, "V": p.V0},
    )
    fig, ax = plt.subplots()
    panels.sliding_profiles(ax, run)
    rho_line, v_line = ax.lines
    np.testing.assert_allclose(rho_line.get_xdata(), s.rho, atol=1e-3)
    assert v_line.get_xdata()[0] == pytest.approx(1.0)
    assert "d_p" in ax.get_ylabel()
    plt.close(fig)


def test_time_panels(stick_slip):
    fig, axes = plt.subplots(5)
    panels.deflection(axes[0], stick_slip, "x", t_span=50.0)
    t = stick_slip.series.t
    assert axes[0].lines[0].get_xdata().min() >= t[-1] - 50.0
    panels.slip_structure(axes[1:4], stick_slip)
    slip = detect_slips(stick_slip)[0]
    assert axes[1].lines[0].get_ydata().max() == pytest.approx(slip.v_max, rel=1e-6)
    assert "sqrt" in axes[1].get_ylabel() and "m_p" in axes[3].get_ylabel()
    mesh = panels.order_parameter_spacetime(axes[4], stick_slip)
    deficit = mesh.get_array()  # 1 - rho, clipped to [1e-5, 1] for the log scale
    assert deficit.min() >= 1e-5 and deficit.max() > 0.1
    plt.close(fig)


def test_period_and_loop_panels(stick_slip):
    other = run_pde(P.replace(eps=0.1), Noise(rate=1e-4), t_end=112.0)
    fig, (ax_a, ax_b) = plt.subplots(2)
    panels.period_vs_noise(ax_a, {10.0: [(1e-6, stick_slip), (1e-5, other)]})
    np.testing.assert_allclose(
        ax_a.lines[0].get_ydata(), [slip_statistics(r)["period_mean"] for r in (stick_slip, other)]
    )
    panels.stress_velocity_loop(ax_b, {0.02: stick_slip, 0.1: other})
    assert len(ax_b.lines) == 2
    plt.close(fig)


def test_sweep_panel_and_coexistence_window(tmp_path):
    spec = SweepSpec(model="reduced", V0=(0.01, 0.02, 0.05, 0.1), kappas=(2.7,))
    rows = run_sweep(spec, tmp_path, jobs=1, progress=False)
    fig, ax = plt.subplots()
    panels.peak_velocity_vs_V0(ax, rows)
    assert len(ax.lines) == 3  # up, down, V_m = V0
    plt.close(fig)
    window = coexistence_window(rows, 2.7)
    up = {r["V0"]: r["regime"] for r in rows if r["direction"] == "up"}
    assert window is not None and up[window[0]] == "stick-slip"
    assert coexistence_window(rows, 10.0) is None


def test_coexistence_matches_the_branches_points_a_rounding_apart_and_tells_the_reverse():
    def row(kappa, direction, V0, regime):
        return {"kappa": kappa, "direction": direction, "V0": V0, "regime": regime}

    rows = [
        row(5.0, "up", 0.246, "stick-slip"),
        row(5.0, "up", 0.3106, "stick-slip"),
        row(5.0, "up", 0.3922, "sliding"),
        row(5.0, "down", 0.3101, "oscillating sliding"),
        row(5.0, "down", 0.246, "stick-slip"),
        row(10.0, "up", 0.3106, "sliding"),
        row(10.0, "down", 0.3101, "stick-slip"),
        row(10.0, "down", 0.2, "sliding"),  # no up point at 0.2: no verdict there
    ]
    assert coexistence_window(rows, 5.0) == (0.3106, 0.3106)
    assert coexistence_window(rows, 5.0, reverse=True) is None
    assert coexistence_window(rows, 10.0) is None
    assert coexistence_window(rows, 10.0, reverse=True) == (0.3106, 0.3106)
    far = [row(5.0, "up", 0.30, "stick-slip"), row(5.0, "down", 0.31, "sliding")]
    assert coexistence_window(far, 5.0) is None  # 3 % apart: not the same V0
    refined = [row(5.0, "up", 0.3101, "sliding"), row(5.0, "up", 0.27, "stick-slip")]
    joined = joined_sweeps([rows, refined])
    # the refining sweep's 0.3101 replaces the coarse 0.3106 of that branch alone
    assert len(joined) == len(rows) + 1 and joined[-2:] == refined
    assert coexistence_window(joined, 5.0) is None
    assert [r["V0"] for r in joined if r["kappa"] == 5.0 and r["direction"] == "down"] == [
        0.3101,
        0.246,
    ]


def test_crosscheck_panels_go_logarithmic_only_where_a_column_is_far_off():
    from stickslip.analysis.figures.crosscheck import wants_log_axis

    assert wants_log_axis([0.36, 0.37, 2.9])  # the calibrated onset beside the MD's
    assert not wants_log_axis([4.6, 8.7, 16.7])  # slip durations: a linear axis reads them
    assert not wants_log_axis([-0.2, 0.5, 10.0])  # a negative value has no log axis
    assert not wants_log_axis([])


def test_the_finite_size_figure_draws_lengths_with_and_without_surface_rows(tmp_path):
    rng = np.random.default_rng(1)
    keys = ("deflection_drop", "slip_duration", "v_max", "period")

    def length(n, surface):
        found = {"events": {k: [list(rng.exponential(1.0, n))] * 2 for k in keys}}
        if surface:
            found["surface"] = {"slip_extent": [[0.4, 0.6]], "plate_stuck": [[30.0, 34.0]]}
        return found

    files = finite_size_figure({50.0: length(20, False), 100.0: length(12, True)}, tmp_path / "f")
    assert sorted(f.name for f in files) == ["f.pdf", "f.png"]
    assert all(f.stat().st_size > 1000 for f in files)
    x, p = survival(np.array([3.0, 1.0, 2.0]))
    assert x.tolist() == [1.0, 2.0, 3.0] and p == pytest.approx([1.0, 2 / 3, 1 / 3])


def test_the_diagram_draws_each_point_at_its_regime_and_the_boundaries_where_given(tmp_path):
    rows = [
        {"kappa": k, "direction": d, "V0": v, "regime": regime, "V_m": max(v, 0.2)}
        for k in (2.7, 10.0)
        for d, switch in (("up", 0.5), ("down", 0.2))
        for v in (0.03, 0.1, 0.3, 1.0)
        for regime in (("stick-slip" if v < switch else "sliding"),)
    ]
    fig, ax = plt.subplots()
    regime_points(ax, rows)
    drawn = {c.get_label(): c.get_offsets() for c in ax.collections}
    up_filled = drawn["MD up: stick-slip"]
    assert sorted(map(tuple, up_filled)) == sorted(
        (v, k * OFFSET) for k in (2.7, 10.0) for v in (0.03, 0.1, 0.3)
    )
    assert np.allclose(sorted(drawn["MD down: sliding"][:, 0]), [0.3, 0.3, 1.0, 1.0])
    assert (
        np.all(drawn["MD down: sliding"][:, 1] < 10.0) and "MD up: oscillating sliding" not in drawn
    )
    bounds = {
        "pde": {2.7: {"up": 0.4, "down": 0.2, "linear": 0.23}, 10.0: {"up": np.nan, "down": 0.2}}
    }
    boundary_lines(ax, bounds, beyond=1.0)
    lines = {line.get_label(): line.get_xydata() for line in ax.lines}
    assert lines["pde: down"].tolist() == [[0.2, 2.7], [0.2, 10.0]]
    assert lines["pde: up"].tolist() == [[0.4, 2.7], [1.0, 10.0]]  # none in range: its end
    assert [line.get_marker() for line in ax.lines].count(">") == 1
    assert lines["pde: linear"][0].tolist() == [0.23, 2.7] and np.isnan(lines["pde: linear"][1, 0])
    plt.close(fig)
    files = diagram_figure(rows, bounds, tmp_path / "d")
    assert sorted(f.name for f in files) == ["d.pdf", "d.png"]
