"""The stress cell's steps judged and pooled (analysis/cell.py), and the joint fit of the fluid
branch with the edges (analysis/calibration.py): a step still accelerating or still drifting
is refused by the criterion that sees it, the cells' spread enters the errors, the joint fit's
68 % intervals cover synthetic truths as often as they should, and a constant that ends on
its bound gets a one-sided interval."""

import math

import numpy as np
import pytest

from stickslip.analysis import calibration as cal
from stickslip.analysis import cell
from stickslip.continuum.order_parameter import bistability_edge
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.core.runformat import Profiles, Run, Series

P, WALL = 20.0, 2.0  # normal load and wall mass per unit length
STEP = 10.0


def _cell_run(delta, accelerate=0.0, drift=0.0, seed=0):
    """A fluid step of a uniform-delta run: the wall at V = 2 (+ ``accelerate`` t), the
    measured stress the applied less the wall's inertia, rho 0.9 (+ ``drift`` t) with noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, STEP, 0.01)
    V = 2.0 + accelerate * t + rng.normal(0, 0.05, t.size)
    sigma = -(delta * P - WALL * accelerate) + rng.normal(0, 0.05, t.size)
    zero = np.zeros(t.size)
    tp = np.arange(0.02, STEP, 0.04)
    rho = 0.9 + drift * tp + rng.normal(0, 0.01, tp.size)
    profiles = Profiles(
        y=-np.arange(0.5, 3), t=tp, rho=np.repeat(rho[:, None], 3, 1), v=np.zeros((tp.size, 3))
    )
    run = Run(
        model="md-uniform-delta",
        parameters={"p": P, "wall_mass": WALL, "delta_schedule": [[0.0, delta]]},
        series=Series(t=t, x=zero, V=V, sigma=sigma, F=zero, Delta=zero),
        profiles=profiles,
    )
    steps = cal.stress_steps(run, settling_time=0.5 * STEP)
    return run, steps, cal.layer_rho(run, 1, "")


@pytest.mark.parametrize(
    "accelerate, drift, failed",
    [
        (0.0, 0.0, ()),
        (0.5, 0.0, ("acceleration", "stress balance")),  # m_w a = 1 of delta P = 6.4
        (0.0, 0.004, ("rho drift",)),  # 0.01 over the steady part, far beyond its error
    ],
)
def test_a_step_still_accelerating_or_drifting_is_refused_by_its_criterion(
    accelerate, drift, failed
):
    run, steps, rho_t = _cell_run(0.32, accelerate, drift)
    judged = cell.judge_steps(run, steps, rho_t, 0.5)
    assert judged.fluid.tolist() == [True]
    assert judged.failed == (failed,)
    assert judged.steady.tolist() == [not failed]
    if accelerate:
        assert judged.inertial_fraction[0] == pytest.approx(WALL * accelerate / (0.32 * P), rel=0.1)


def test_the_cells_spread_enters_each_points_error():
    deltas = np.array([0.30, 0.32, 0.34])
    sem = np.full(3, 0.001)

    def steps(offset):
        return cal.StressSteps(deltas, deltas, deltas, 0.9 - deltas + offset, sem, deltas, sem)

    points = cell.pooled_fluid_points(
        {"a": (steps(0.0), np.ones(3, bool)), "b": (steps(0.02), np.ones(3, bool))}
    )
    # per delta two points 0.02 apart: sample variance 2e-4, less the block errors' 1e-6
    assert points.between_cell_sd == pytest.approx(math.sqrt(2e-4 - 1e-6))
    assert points.rho_sem == pytest.approx(math.hypot(0.001, points.between_cell_sd))
    assert points.cell == ("a", "a", "a", "b", "b", "b")


def test_an_edge_pools_the_cells_brackets_with_their_spread_and_width():
    edge = cell.pooled_edge({"a": [(0.38, 0.40)], "b": [(0.36, 0.38)], "c": []})
    assert edge.value == pytest.approx(0.38) and edge.cells == ("a", "b")
    spread = np.std([0.39, 0.37], ddof=1) / math.sqrt(2)
    assert edge.standard_error == pytest.approx(math.hypot(spread, 0.02 / math.sqrt(12)))
    assert cell.pooled_edge({"a": []}) is None


TRUE = {"rho_star": 0.95, "delta_star": 0.27, "A": 0.04}
SWEEP = np.arange(0.28, 0.401, 0.01)


def test_the_joint_fit_recovers_known_constants_within_its_errors():
    """40 synthetic cells (the fluid branch with noise 0.004, both edges measured to 0.01):
    each constant's 68 % interval covers the truth in 50-85 % of them."""
    edge = bistability_edge(ContinuumParameters(**TRUE))
    covered = dict.fromkeys(TRUE, 0)
    for seed in range(40):
        rng = np.random.default_rng(100 + seed)
        rho = cal.fluid_branch_rho(SWEEP, **TRUE) + rng.normal(0, 0.004, SWEEP.size)
        fit = cal.fit_fluid_branch(
            SWEEP,
            rho,
            np.full(SWEEP.size, 0.004),
            failure=(edge + rng.normal(0, 0.01), 0.01),
            refreeze=(TRUE["delta_star"] + rng.normal(0, 0.01), 0.01),
        ).fit
        assert not fit.on_bound
        for name, value in TRUE.items():
            covered[name] += abs(fit.values[name] - value) <= fit.standard_errors[name]
    for name, n in covered.items():
        assert 20 <= n <= 34, (name, n)


def test_a_constant_on_its_bound_gets_a_one_sided_interval():
    """A flat fluid branch: Eq. 2's form puts delta_* and A on their lower bounds, which the
    data do not move them from; their intervals run from the bound, the rest have errors."""
    rng = np.random.default_rng(3)
    d = np.arange(0.30, 0.401, 0.01)
    fit = cal.fit_fluid_branch(d, 0.92 + rng.normal(0, 0.003, d.size), np.full(d.size, 0.003)).fit
    assert fit.on_bound == {"delta_star": "lower", "A": "lower"}
    low, high = fit.interval_95["A"]
    assert low == pytest.approx(1e-3) and fit.values["A"] == pytest.approx(low)
    assert 1e-3 < high < 0.1
    assert fit.interval_95["delta_star"][1] == pytest.approx(0.30)  # not bounded: all of it
    assert "rho_star" not in fit.on_bound and fit.standard_errors["rho_star"] > 0
