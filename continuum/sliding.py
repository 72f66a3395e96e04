r"""Steady sliding (Fig. 1): the stationary solution of Eqs. 1–4 and its linear stability.

In steady sliding the plate moves at V = V0 and the spring holds Delta = -sigma/kappa. The
order parameter solves the stationary Eq. 2 with the stress given by Eq. 4,

.. math::

    D\rho'' = f(\rho, -\sigma/(m-y)), \qquad \sigma\, I(\rho) = -\mu_f V_0,

which is found by Newton's method on the discretised system (tridiagonal in rho, bordered by
sigma), started from pseudo-time steps of the same system (implicit Euler in rho at fixed V).
The velocity profile follows from Eq. 3, v(y)/V = int_{-Ly}^y (1 - rho)^q / I.

Stability: the slip-mode system (Eqs. 1, 2, 4 with sigma eliminated) linearised about the
steady state, for the variables (rho_j, Delta, V), with eigenvalues of

.. math::

    \epsilon\dot\rho = D\rho'' - f(\rho, \delta(\sigma(\rho, V))),\quad \dot\Delta = V_0 - V,
    \quad m\dot V = \sigma(\rho, V) + \kappa\Delta, \quad \sigma = -\mu_f V / I(\rho).

Sliding is linearly stable when every eigenvalue has a negative real part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigvals
from scipy.linalg.lapack import dgtsv

from stickslip.continuum.order_parameter import DEFAULT_DY, EQ2, DepthGrid, Reaction
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.continuum.plate import (
    fluidity_integral,
    fluidity_integral_gradient,
    velocity_profile,
)
from stickslip.core.validation import positive, raise_problems


@dataclass(frozen=True)
class SteadySliding:
    """A stationary sliding state.

    Attributes
    ----------
    y, rho, v : ndarray
        Depths, order parameter and velocity profile (v(0) = V0).
    sigma : float
        Shear stress on the plate (negative).
    stress_ratio : float
        |sigma|/m = delta(0).
    """

    y: np.ndarray
    rho: np.ndarray
    v: np.ndarray
    sigma: float
    stress_ratio: float


class SlidingSolveError(RuntimeError):
    """The stationary sliding state was not found."""


def _newton(
    p: ContinuumParameters,
    grid: DepthGrid,
    rho: np.ndarray,
    sigma: float,
    inv_dt: float,
    rho_old: np.ndarray,
    tol: float = 1e-12,
    max_iter: int = 50,
    reaction: Reaction = EQ2,
):
    """Newton on  eps (rho - rho_old) inv_dt = D rho'' - f,  sigma I + mu_f V0 = 0."""
    lower, diag, upper = grid.laplacian_bands()
    inv_p = 1.0 / (p.m - grid.y)
    rho = rho.copy()
    for _ in range(max_iter):
        f, f_rho, f_delta = reaction.with_derivatives(rho, -sigma * inv_p, p)
        r_rho = p.D * grid.laplacian(rho) - f - p.eps * inv_dt * (rho - rho_old)
        I = fluidity_integral(rho, grid, p.q)
        r_c = sigma * I + p.mu_f * p.V0
        rhs = np.column_stack([-r_rho, -f_delta * inv_p])  # d r_rho/d sigma = f_delta/(m - y)
        d = p.D * diag - f_rho - p.eps * inv_dt
        _, _, _, sol, info = dgtsv(p.D * lower, d, p.D * upper, rhs)
        if info != 0:
            raise SlidingSolveError(f"singular Jacobian (info={info})")
        c_row = sigma * fluidity_integral_gradient(rho, grid, p.q)
        pivot = c_row @ sol[:, 1] + I
        if not np.isfinite(pivot) or pivot == 0.0:  # rho = 1 throughout: nothing flows
            raise SlidingSolveError("the layer froze solid (rho = 1 at every depth)")
        dsigma = (-r_c - c_row @ sol[:, 0]) / pivot
        drho = sol[:, 0] + dsigma * sol[:, 1]
        step = 1.0
        while sigma + step * dsigma >= 0:  # keep the stress resisting (damped Newton)
            step *= 0.5
        rho = np.minimum(rho + step * drho, 1.0)  # rho > 1 is no state of the layer
        sigma += step * dsigma
        if (
            step == 1.0
            and np.abs(drho).max() < tol
            and abs(dsigma) < tol * abs(sigma)
            and abs(r_c) < 1e-8 * p.mu_f * p.V0
        ):
            return rho, sigma
    raise SlidingSolveError("Newton did not converge")


def steady_sliding(
    p: ContinuumParameters,
    dy: float = DEFAULT_DY,
    guess: SteadySliding | None = None,
    reaction: Reaction = EQ2,
) -> SteadySliding:
    """The stationary sliding state at V0 (pseudo-time continuation, then Newton).

    ``guess`` (e.g. the state at a nearby V0) skips the pseudo-time stage; ``reaction`` is
    the local term of the order-parameter equation (default: Eq. 2's).
    """
    raise_problems([positive("V0", p.V0)])
    grid = DepthGrid.uniform(p.Ly, dy)
    if guess is not None and guess.y.size == grid.size:
        try:
            rho, sigma = _newton(p, grid, guess.rho, guess.sigma, 0.0, guess.rho, reaction=reaction)
            return _package(p, grid, rho, sigma)
        except SlidingSolveError:
            pass
    # Start fluid near the surface; march in pseudo-time (implicit Euler at fixed V = V0)
    # with growing steps, trying the stationary Newton from time to time.
    rho = 1.0 - 0.6 * np.exp(grid.y / 2.0)
    sigma = -p.mu_f * p.V0 / fluidity_integral(rho, grid, p.q)
    dt = 1e-2
    for k in range(200):
        rho, sigma = _newton(p, grid, rho, sigma, 1.0 / dt, rho, reaction=reaction)
        dt *= 1.5
        if k % 5 == 4:
            try:
                rho_s, sigma_s = _newton(
                    p, grid, rho, sigma, 0.0, rho, max_iter=30, reaction=reaction
                )
                return _package(p, grid, rho_s, sigma_s)
            except SlidingSolveError:
                pass
    raise SlidingSolveError(f"no steady sliding state found at V0 = {p.V0:g}")


def _package(p, grid, rho, sigma) -> SteadySliding:
    v = velocity_profile(rho, sigma, grid, p.mu_f, p.q)
    return SteadySliding(y=grid.y, rho=rho, v=v, sigma=float(sigma), stress_ratio=-sigma / p.m)


def slip_mode_jacobian(
    p: ContinuumParameters, state: SteadySliding, reaction: Reaction = EQ2
) -> np.ndarray:
    """Jacobian of (rho, Delta, V) -> time derivatives of the slip-mode system at ``state``."""
    grid = DepthGrid.uniform(p.Ly, float(-state.y[1]))
    n = grid.size
    inv_p = 1.0 / (p.m - grid.y)
    sigma, V = state.sigma, p.V0
    _, f_rho, f_delta = reaction.with_derivatives(state.rho, -sigma * inv_p, p)
    I = fluidity_integral(state.rho, grid, p.q)
    dsigma_drho = -sigma / I * fluidity_integral_gradient(state.rho, grid, p.q)
    dsigma_dV = sigma / V
    drho_dsigma = f_delta * inv_p / p.eps  # d(rho_t)/d sigma, from delta = -sigma/(m - y)
    lower, diag, upper = grid.laplacian_bands()
    J = np.zeros((n + 2, n + 2))
    J[np.arange(n), np.arange(n)] = (p.D * diag - f_rho) / p.eps
    J[np.arange(n - 1), np.arange(1, n)] = p.D * upper / p.eps
    J[np.arange(1, n), np.arange(n - 1)] = p.D * lower / p.eps
    J[:n, :n] += np.outer(drho_dsigma, dsigma_drho)
    J[:n, n + 1] = drho_dsigma * dsigma_dV
    J[n, n + 1] = -1.0  # Delta' = V0 - V
    J[n + 1, :n] = dsigma_drho / p.m
    J[n + 1, n] = p.kappa / p.m
    J[n + 1, n + 1] = dsigma_dV / p.m
    return J


def leading_eigenvalue(
    p: ContinuumParameters, state: SteadySliding, reaction: Reaction = EQ2
) -> complex:
    """The eigenvalue of the slip-mode Jacobian with the largest real part."""
    w = eigvals(slip_mode_jacobian(p, state, reaction))
    return complex(w[np.argmax(w.real)])


def stability_threshold(
    p: ContinuumParameters,
    V0_low: float = 0.02,
    V0_high: float = 1.0,
    dy: float = DEFAULT_DY,
    rtol: float = 1e-4,
    reaction: Reaction = EQ2,
) -> float:
    """The V0 above which steady sliding is linearly stable (bisection in log V0).

    Raises ValueError if the leading eigenvalue has the same sign at both ends.
    """

    def growth(V0: float, guess=None):
        q = p.replace(V0=V0)
        state = steady_sliding(q, dy, guess, reaction)
        return leading_eigenvalue(q, state, reaction).real, state

    g_lo, s_lo = growth(V0_low)
    g_hi, s_hi = growth(V0_high)
    if (g_lo > 0) == (g_hi > 0):
        raise ValueError(
            f"leading eigenvalue has one sign on [{V0_low:g}, {V0_high:g}]: {g_lo:.3g}, {g_hi:.3g}"
        )
    lo, hi = math.log(V0_low), math.log(V0_high)
    while hi - lo > rtol:
        mid = 0.5 * (lo + hi)
        g, s = growth(math.exp(mid), s_lo)
        if (g > 0) == (g_lo > 0):
            lo, s_lo = mid, s
        else:
            hi = mid
    return math.exp(0.5 * (lo + hi))
