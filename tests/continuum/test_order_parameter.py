"""Eq. 2: the reaction term, its roots and derivatives, and the depth grid."""

import math

import numpy as np
import pytest

from stickslip.continuum.order_parameter import (
    DepthGrid,
    bistability_edge,
    fluid_roots,
    reaction,
    reaction_with_derivatives,
    stress_ratio,
)
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.core.validation import ParameterError

P = ContinuumParameters()


@pytest.mark.parametrize("delta", [0.26, 0.28, 0.29])
def test_three_roots_in_the_bistable_window(delta):
    rho1, rho2 = fluid_roots(delta, P)
    assert 0 < rho1 < rho2 < 1
    values = reaction(np.array([rho1, rho2, 1.0]), np.full(3, delta), P)
    np.testing.assert_allclose(values, 0.0, atol=1e-14)
    # rho_1 and rho = 1 stable (df/drho > 0), rho_2 unstable
    _, slope, _ = reaction_with_derivatives(np.array([rho1, rho2, 1.0]), np.full(3, delta), P)
    assert slope[0] > 0 and slope[1] < 0 and slope[2] > 0


def test_only_the_solid_below_delta_star():
    assert all(math.isnan(r) for r in fluid_roots(0.2, P))


def test_bistability_edge_is_where_rho2_meets_one():
    edge = bistability_edge(P)
    assert edge == pytest.approx(0.29328, abs=1e-5)  # the paper's "0.3"
    assert fluid_roots(edge, P)[1] == pytest.approx(1.0, abs=1e-12)
    _, slope, _ = reaction_with_derivatives(np.array([1.0]), np.array([edge]), P)
    assert slope[0] == pytest.approx(0.0, abs=1e-12)


def test_derivatives_match_finite_differences(rng):
    rho = rng.uniform(0.3, 1.05, 50)
    delta = rng.uniform(0.1, 0.4, 50)
    f, f_rho, f_delta = reaction_with_derivatives(rho, delta, P)
    h = 1e-6
    np.testing.assert_allclose(f, reaction(rho, delta, P), rtol=0, atol=1e-15)
    fd_rho = (reaction(rho + h, delta, P) - reaction(rho - h, delta, P)) / (2 * h)
    fd_delta = (reaction(rho, delta + h, P) - reaction(rho, delta - h, P)) / (2 * h)
    np.testing.assert_allclose(f_rho, fd_rho, atol=1e-8)
    np.testing.assert_allclose(f_delta, fd_delta, atol=1e-8)


def test_stress_ratio_falls_with_depth():
    y = np.array([0.0, -5.0, -20.0])
    np.testing.assert_allclose(stress_ratio(-6.0, 20.0, y), [0.3, 0.24, 0.15])


def test_grid_operators_are_second_order_and_consistent():
    grid = DepthGrid.uniform(10.0, 0.1)
    assert grid.y[0] == 0.0 and grid.y[-1] == -10.0
    # trapezoid integrates linear functions exactly
    assert grid.integrate(1.0 - 2.0 * grid.y) == pytest.approx(10.0 + 100.0)
    # cos(pi y/Ly) has zero slope at both ends: the mirror Laplacian converges at 2nd order
    errors = []
    for dy in (0.2, 0.1, 0.05):
        g = DepthGrid.uniform(10.0, dy)
        u = np.cos(np.pi * g.y / 10.0)
        errors.append(np.abs(g.laplacian(u) + (np.pi / 10) ** 2 * u).max())
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.05)
    assert errors[1] / errors[2] == pytest.approx(4.0, rel=0.05)
    # the banded form is the same operator
    lower, diag, upper = grid.laplacian_bands()
    u = np.sin(grid.y)
    banded = diag * u
    banded[:-1] += upper * u[1:]
    banded[1:] += lower * u[:-1]
    np.testing.assert_allclose(banded, grid.laplacian(u), rtol=1e-12, atol=1e-9)
    # cumulative integral from the bottom
    np.testing.assert_allclose(
        grid.cumulative_from_bottom(np.ones(grid.size)), grid.y + 10.0, atol=1e-12
    )


def test_grid_rejects_bad_spacing():
    with pytest.raises(ParameterError, match="dy"):
        DepthGrid.uniform(10.0, 0.0)
    with pytest.raises(ParameterError, match="dy"):
        DepthGrid.uniform(10.0, 5.0)
