"""Steady sliding (Fig. 1) and the stability of sliding and of the stuck state."""

import numpy as np
import pytest

from stickslip.continuum.order_parameter import DepthGrid, bistability_edge, reaction
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import run_pde
from stickslip.continuum.plate import fluidity_integral
from stickslip.continuum.sliding import (
    leading_eigenvalue,
    slip_mode_jacobian,
    stability_threshold,
    steady_sliding,
)
from stickslip.continuum.stepping import StepControl
from stickslip.continuum.stuck_state import stuck_growth_rate, stuck_threshold

P = ContinuumParameters()


def test_steady_state_solves_eqs_2_and_4():
    p = P.replace(V0=0.2)
    state = steady_sliding(p)
    grid = DepthGrid.uniform(p.Ly, 0.1)
    residual = p.D * grid.laplacian(state.rho) - reaction(
        state.rho, -state.sigma / (p.m - grid.y), p
    )
    assert np.abs(residual).max() < 1e-9
    assert state.sigma * fluidity_integral(state.rho, grid, p.q) == pytest.approx(-p.mu_f * p.V0)
    assert state.v[0] == pytest.approx(p.V0)


def test_fig1_profiles():
    """Velocity near-linear at the surface with an exponential creep tail below; rho low in
    the shear layer and -> 1 at depth."""
    state = steady_sliding(P.replace(V0=0.2))
    y, v = state.y, state.v / 0.2
    assert state.rho[0] < 0.6 and state.rho[-1] > 0.999
    top = y > -1.0
    slope = np.polyfit(y[top], v[top], 1)
    assert np.abs(np.polyval(slope, y[top]) - v[top]).max() < 0.02  # near-linear
    tail = (y < -6.0) & (y > -14.0)
    rate = np.gradient(np.log(v[tail]), y[tail])  # local 1/(decay length)
    assert np.all((rate > 0.8) & (rate < 2.0))  # exponential, length ~ 1 d_p


def test_stationary_stress_converges_at_second_order_in_dy():
    values = [steady_sliding(P.replace(V0=0.5), dy).stress_ratio for dy in (0.4, 0.2, 0.1, 0.05)]
    errors = np.abs(np.diff(values))
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.15)
    assert errors[1] / errors[2] == pytest.approx(4.0, rel=0.15)


def test_jacobian_matches_finite_differences():
    """The slip-mode Jacobian against differences of the right-hand side it linearises."""
    p = P.replace(V0=0.3)
    state = steady_sliding(p)
    grid = DepthGrid.uniform(p.Ly, 0.1)
    n = grid.size

    def rhs(u):
        rho, Delta, V = u[:n], u[n], u[n + 1]
        sigma = -p.mu_f * V / fluidity_integral(rho, grid, p.q)
        rho_t = (p.D * grid.laplacian(rho) - reaction(rho, -sigma / (p.m - grid.y), p)) / p.eps
        return np.concatenate([rho_t, [p.V0 - V, (sigma + p.kappa * Delta) / p.m]])

    u0 = np.concatenate([state.rho, [-state.sigma / p.kappa, p.V0]])
    J = slip_mode_jacobian(p, state)
    cols = [0, 5, 40, n - 1, n, n + 1]
    for j in cols:
        h = 1e-6 * max(1.0, abs(u0[j]))
        e = np.zeros_like(u0)
        e[j] = h
        fd = (rhs(u0 + e) - rhs(u0 - e)) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())


def test_sliding_turns_stable_above_a_threshold_and_0_2_is_just_below_it():
    V_c = stability_threshold(P, rtol=1e-2)
    assert 0.2 < V_c < 0.3
    lam = leading_eigenvalue(P.replace(V0=0.2), steady_sliding(P.replace(V0=0.2)))
    assert lam.real > 0
    assert abs(lam.imag) == pytest.approx(P.omega, rel=0.05)  # the plate's own oscillation


def test_stationary_solution_matches_a_long_time_dependent_run():
    """At V0 = 0.5 (stable; from rest the plate would stick-slip: the two coexist) a run
    started 5 % off the stationary state, with the paper's noise, settles back onto it."""
    p = P.replace(V0=0.5)
    state = steady_sliding(p)
    start = {"rho": state.rho, "Delta": -state.sigma / p.kappa, "V": 1.05 * p.V0}
    run = run_pde(
        p, Noise(rate=1e-4), t_end=1000.0, initial=start, control=StepControl(rtol=1e-6, h_max=1.0)
    )
    s = run.series
    assert np.all(s.extra["phase"] == 1)
    late = s.t > 900.0
    assert -s.sigma[late].mean() / p.m == pytest.approx(state.stress_ratio, rel=1e-3)
    assert run.profiles.rho[-1][0] == pytest.approx(state.rho[0], rel=1e-3)
    assert np.ptp(s.V[late]) < 1e-3 * p.V0


def test_stuck_state_threshold():
    """Diffusion into the stable depth raises the threshold above the local bistable edge."""
    edge = bistability_edge(P)
    threshold = stuck_threshold(P)
    assert threshold > edge + 0.03
    assert stuck_growth_rate(threshold - 1e-3, P) < 0 < stuck_growth_rate(threshold + 1e-3, P)
    assert stuck_threshold(P, dy=0.1) == pytest.approx(threshold, abs=1e-5)
    assert stuck_threshold(P.replace(Ly=40.0)) == pytest.approx(threshold, abs=1e-5)
    # no diffusion: back to the local edge
    assert stuck_threshold(P.replace(D=1e-8)) == pytest.approx(edge, abs=1e-4)
