"""The closed forms of the theory, each checked against direct integration."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import solve_banded

from stickslip.continuum.analytic import (
    fluid_root_equal_spacing,
    front_constants,
    front_profile,
    slip_duration,
    slip_duration_as_printed,
    slip_stress,
)
from stickslip.continuum.order_parameter import DepthGrid, reaction_with_derivatives
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.continuum.plate import fluidity_integral

P = ContinuumParameters()


def test_C0_C1_from_the_GL_parameters():
    C0, C1 = front_constants(P)
    assert round(C0, 2) == 12.66 and f"{C0:.4g}" == "12.66"  # paper: 12.65 (rounded down)
    assert f"{C1:.4g}" == "326.4"
    assert slip_stress(P) == pytest.approx(math.sqrt(C1 / C0))
    # C0 scales as 1/m^2 and both as 1/eps
    C0b, C1b = front_constants(P.replace(m=40.0, eps=0.04))
    assert C0b == pytest.approx(C0 / 8) and C1b == pytest.approx(C1 / 2)


def _slip_by_integration(sigma_max, sigma_slip, p):
    """Eq. 1 with constant stress -sigma_slip from V = 0, Delta = sigma_max/kappa: time to V = 0."""

    def rhs(t, u):
        Delta, V = u
        return [p.V0 - V, (-sigma_slip + p.kappa * Delta) / p.m]

    def stopped(t, u):
        return u[1]

    stopped.terminal, stopped.direction = True, -1
    sol = solve_ivp(
        rhs, (1e-9, 1e4), [sigma_max / p.kappa, 1e-12], events=stopped, rtol=1e-11, atol=1e-13
    )
    return sol.t_events[0][0]


@pytest.mark.parametrize("V0", [0.3, 0.1, 0.01, 0.001])
def test_eq10_as_derived_matches_integration_and_the_printed_form_does_not(V0):
    p = P.replace(V0=V0)
    sigma_max, sigma_slip = 7.0, 5.08
    exact = _slip_by_integration(sigma_max, sigma_slip, p)
    assert slip_duration(sigma_max, sigma_slip, p) == pytest.approx(exact, rel=1e-6)
    printed = slip_duration_as_printed(sigma_max, sigma_slip, p)
    assert abs(printed - exact) > 1e-3 * exact
    assert printed < math.pi / p.omega < exact  # pulling makes the slip longer, not shorter


def test_eq10_limits():
    assert slip_duration(7.0, 5.0, P.replace(V0=1e-9)) == pytest.approx(math.pi / P.omega, rel=1e-6)
    # no stress excess: the plate swings a full period before it stops
    assert slip_duration(5.0, 5.0, P) == pytest.approx(2 * math.pi / P.omega)


def test_reduced_stress_uses_the_layer_depth_to_the_first_power():
    """Eq. 4 over the front of Eq. 8 grows as (1 - rho_1)^q xi, not [(1 - rho_1) xi]^q."""
    grid = DepthGrid.uniform(160.0, 0.05)
    depths = np.array([40.0, 60.0, 80.0])  # well past the front's width 1/k = 7.5
    integrals = [fluidity_integral(front_profile(grid.y, xi, P), grid, P.q) for xi in depths]
    slope = np.diff(integrals) / np.diff(depths)
    rho1 = fluid_root_equal_spacing(P)
    np.testing.assert_allclose(slope, (1 - rho1) ** P.q, rtol=1e-4)
    printed = ((1 - rho1) * depths) ** P.q
    assert np.all(printed > 5 * np.array(integrals))


def _front_speed(delta, p, depth=80.0, dy=0.2, dt=0.02, t_end=3.0):
    """Speed of the front of Eq. 8 under Eq. 2 at a uniform stress ratio, by implicit Euler."""
    grid = DepthGrid.uniform(depth, dy)
    rho = front_profile(grid.y, depth / 2, p)
    lower, diag, upper = grid.laplacian_bands()
    d = np.full(grid.size, delta)
    level = 0.5 * (1 + fluid_root_equal_spacing(p))

    def front(r):
        j = np.flatnonzero(r > level)[0]  # first node below the front (y decreasing)
        f = (r[j - 1] - level) / (r[j - 1] - r[j])
        return -(grid.y[j - 1] - f * grid.dy)

    times, positions = [], []
    for k in range(int(round(t_end / dt))):
        new = rho.copy()
        for _ in range(20):
            f, f_rho, _ = reaction_with_derivatives(new, d, p)
            res = p.eps * (new - rho) / dt - p.D * grid.laplacian(new) + f
            ab = np.zeros((3, grid.size))
            ab[0, 1:] = -p.D * upper
            ab[1] = p.eps / dt - p.D * diag + f_rho
            ab[2, :-1] = -p.D * lower
            step = solve_banded((1, 1), ab, -res)
            new += step
            if np.abs(step).max() < 1e-12:
                break
        rho = new
        if (k + 1) * dt >= 1.0:  # after the start-up transient
            times.append((k + 1) * dt)
            positions.append(front(rho))
    return np.polyfit(times, positions, 1)[0]


def test_eq9_front_speed_matches_integration_of_eq2():
    """Eq. 9 at m -> infinity (uniform delta): xi' = C0 m^2 delta^2 - C1, near the standing front.

    Direct integration confirms the slope of the speed in delta, and that the front stands
    where the roots of Eq. 7 are equally spaced, rho_*^2 e^{-A(delta^2 - delta_*^2)} =
    rho_1 rho_2. Eq. 9's C1 uses e^{-x} ~ 1 - x, which puts the standing front 1e-4 lower
    in delta (sqrt(C1/C0)/m = 0.25392 instead of 0.25402).
    """
    C0, C1 = front_constants(P)
    delta_slip = slip_stress(P) / P.m
    step = 5e-4
    lo, hi = _front_speed(delta_slip - step, P), _front_speed(delta_slip + step, P)
    slope = (hi - lo) / (2 * step)
    assert slope == pytest.approx(2 * C0 * P.m**2 * delta_slip, rel=0.05)
    standing = delta_slip - step - lo / slope
    rho1 = fluid_root_equal_spacing(P)
    rho2 = (2 * P.rho_star + 1) / 3
    exact = math.sqrt(P.delta_star**2 - math.log(rho1 * rho2 / P.rho_star**2) / P.A)
    assert standing == pytest.approx(exact, abs=3e-5)
    assert exact - delta_slip == pytest.approx(1.0e-4, abs=0.1e-4)
