r"""Implicit time stepping of the continuum theory, Eqs. 1–6.

Unknowns at each step: rho at the N grid nodes, the shear stress sigma, the spring
deflection Delta and the plate velocity V. One system covers both phases
(:mod:`stickslip.continuum.plate`):

.. math::

    \epsilon\dot\rho = D\rho'' - f(\rho, -\sigma/(m-y)) - \epsilon\,\eta(t),\qquad
    \dot\Delta = V_0 - V,\qquad
    m_\mathrm{eff}\dot V = \sigma + \kappa\Delta,\qquad
    \sigma I(\rho) + \mu_f V = 0,

with m_eff = m in slip (Eq. 1) and m_eff = 0 in stick (Eq. 5), and eta the noise rate. The
steps are second-order backward differences (BDF2, variable step) with a backward Euler step
at the start and after each stick/slip switch; each step is solved by Newton's method. Its
Jacobian is a tridiagonal block for rho (diffusion and reaction) bordered by one column (the
stress in delta(y)) and one row (the stress in the fluidity integral), so each Newton
iteration costs one tridiagonal solve with two right-hand sides and a 3x3 elimination. No
step size limit comes from diffusion (dy^2 eps/D), the reaction (eps) or the plate drag
mu_f/(m I), which is stiff at slip onset where I is small.

The switch time (|V| reaching V_tr, or both |V| and the velocity the layer would hold the
plate at falling below it; :mod:`stickslip.continuum.plate`) is located by re-taking the step
that crosses it with a shorter length, so that the switch does not cost an order of accuracy.

Noise: each step of length h subtracts from every node a value uniform in [0, rate h]
(:class:`stickslip.continuum.parameters.Noise`); the same seed gives the same run.

rho is kept <= 1 after each step. Above the solid, Eq. 2 has the root rho_2 > 1 once
delta > delta_c, and rho = 1 is unstable towards it; the noise only lowers rho, but an
overshoot of the implicit step (when the layer refreezes) would otherwise grow into that
unphysical branch.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.linalg.lapack import dgtsv, dstebz

from stickslip.continuum.bdf2 import integrate
from stickslip.continuum.order_parameter import DEFAULT_DY, EQ2, DepthGrid, Reaction
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.plate import (
    SLIP,
    STICK,
    fluidity_integral,
    held_velocity,
    phase_after_switch,
    slip_switch_value,
    solid_deficit,
    stick_switch_value,
    velocity_profile,
)
from stickslip.continuum.recording import Recorder
from stickslip.continuum.stepping import StepControl, StepFailure
from stickslip.core.runformat import Run
from stickslip.core.validation import in_range, positive, raise_problems

DEFAULT_CONTROL = StepControl(rtol=1e-5, h_max=0.3)


class ImplicitGLPlate:
    """Discretised Eqs. 1–6 as an implicit system for :func:`stickslip.continuum.bdf2.integrate`.

    The state vector is ``[rho_0 .. rho_{N-1}, sigma, Delta, V]``; the mode is the phase.

    Parameters
    ----------
    params : ContinuumParameters
        The physics.
    grid : DepthGrid
        The depth grid of Eq. 2.
    growth_step : float
        Adaptive steps in stick keep lambda h below this, lambda the growth rate of the
        least stable mode of Eq. 2 linearised about the current state (the noise makes a
        local error estimate of rho meaningless there, see :data:`DEFAULT_CONTROL`).
    newton_tol : float
        Newton stops when the update is below this (absolute for rho, relative for sigma
        and Delta, relative to V_tr for V).
    reaction : Reaction
        The local term of Eq. 2 (default: Eq. 2 itself).
    """

    def __init__(
        self,
        params: ContinuumParameters,
        grid: DepthGrid,
        growth_step: float = 0.1,
        newton_tol: float = 1e-10,
        reaction: Reaction = EQ2,
    ):
        self.p = params
        self.reaction = reaction.with_derivatives
        self.grid = grid
        self.n = grid.size
        self.growth_step = growth_step
        self.newton_tol = newton_tol
        lower, diag, upper = grid.laplacian_bands()
        self._d_lower = params.D * lower
        self._d_upper = params.D * upper
        self._d_diag = params.D * diag
        self._inv_pressure = 1.0 / (params.m - grid.y)
        self._last_f_rho = self.reaction(np.ones(grid.size), 0.0 * grid.y, params)[1]
        self._perturbed = True
        self._scale_slip = (1e-2 * params.m / params.kappa, params.V_tr)

    def pack(self, rho: np.ndarray, sigma: float, Delta: float, V: float) -> np.ndarray:
        return np.concatenate([rho, [sigma, Delta, V]])

    def unpack(self, y: np.ndarray) -> tuple[np.ndarray, float, float, float]:
        n = self.n
        return y[:n], float(y[n]), float(y[n + 1]), float(y[n + 2])

    def solve(
        self,
        h: float,
        beta: float,
        history: np.ndarray,
        guess: np.ndarray,
        phase: int,
        noise_increment: np.ndarray | None,
    ) -> np.ndarray:
        """Solve one implicit step  y - history = beta h F(y)  by Newton's method.

        ``noise_increment`` is the value subtracted from rho over the step.
        """
        p, grid, n = self.p, self.grid, self.n
        hist_delta, hist_v = history[n + 1], history[n + 2]
        rho = guess[:n].copy()
        sigma, Delta, V = guess[n], guess[n + 1], guess[n + 2]
        bh = beta * h
        c = bh / p.eps
        m_eff = p.m if phase == SLIP else 0.0
        k = p.kappa * bh + m_eff / bh
        lower = -c * self._d_lower
        upper = -c * self._d_upper
        forcing = history[:n] if noise_increment is None else history[:n] - beta * noise_increment
        rhs = np.empty((n, 2))
        weights, inv_p, qm1 = grid.weights, self._inv_pressure, p.q - 1.0
        tol = self.newton_tol
        for _ in range(12):
            f, f_rho, f_delta = self.reaction(rho, -sigma * inv_p, p)
            u = solid_deficit(rho)
            u_q1 = u**qm1
            I = weights @ (u_q1 * u)
            # -residual of the rho rows, and -d(residual)/d(sigma)
            np.subtract(forcing - rho, c * f, out=rhs[:, 0])
            rhs[:, 0] += c * p.D * grid.laplacian(rho)
            np.multiply(f_delta, c * inv_p, out=rhs[:, 1])
            r_delta = Delta - hist_delta - bh * (p.V0 - V)
            r_v = m_eff / bh * (V - hist_v) - sigma - p.kappa * Delta
            r_c = sigma * I + p.mu_f * V
            diag = (1.0 - c * self._d_diag) + c * f_rho
            _, _, _, sol, info = dgtsv(lower, diag, upper, rhs, overwrite_b=1)
            if info != 0:
                raise StepFailure(f"singular tridiagonal system (info={info}) at h={h:g}")
            c_row = (-p.q * sigma) * (weights * u_q1)
            a = c_row @ sol[:, 1] + I
            b = -r_c - c_row @ sol[:, 0]
            r0 = r_v + p.kappa * r_delta
            dV = (b - a * r0) / (a * k + p.mu_f)
            dsigma = r0 + k * dV
            dDelta = -r_delta - bh * dV
            drho = sol[:, 0] + dsigma * sol[:, 1]
            rho += drho
            sigma += dsigma
            Delta += dDelta
            V += dV
            if (
                abs(dV) <= tol * p.V_tr
                and abs(dsigma) <= tol * (1.0 + abs(sigma))
                and abs(dDelta) <= tol * (1.0 + abs(Delta))
                and np.abs(drho).max() <= tol
            ):
                self._last_f_rho = f_rho
                # rho <= 1: above the solid, Eq. 2 is unstable towards its root rho_2 > 1
                # once delta > delta_c; an overshoot there is no state of the layer.
                np.minimum(rho, 1.0, out=rho)
                self._perturbed = bool(rho.min() < 1.0)
                return self.pack(rho, sigma, Delta, V)
            if not math.isfinite(sigma + Delta + V):
                break
        raise StepFailure(f"Newton did not converge (h={h:g})")

    def leading_growth_rate(self) -> float:
        """Largest eigenvalue of Eq. 2 linearised about the last solved state, at fixed sigma.

        (D d^2/dy^2 - df/drho)/eps is symmetric in the trapezoid inner product, so its
        symmetrised tridiagonal form gives the eigenvalue by bisection (LAPACK dstebz).
        """
        diag = (self._d_diag - self._last_f_rho) / self.p.eps
        off = np.sqrt(self._d_lower * self._d_upper) / self.p.eps
        _, w, _, _, _ = dstebz(diag, off, 3, 0.0, 0.0, self.n, self.n, 1e-6, "E")
        return float(w[0])

    @staticmethod
    def combine(y1: np.ndarray, c: float, y0: np.ndarray) -> np.ndarray:
        return y1 + c * (y0 - y1)

    def switch_values(self, y: np.ndarray, phase: int):
        p = self.p
        rho, _, Delta, V = self.unpack(y)
        if phase == STICK:
            return (stick_switch_value(V, p.V_tr),)
        held = held_velocity(Delta, fluidity_integral(rho, self.grid, p.q), p.kappa, p.mu_f)
        return (slip_switch_value(V, held, p.V_tr),)

    def mode_after(self, phase: int, k: int) -> int:
        return phase_after_switch(phase)

    def enter(self, old_phase: int, new_phase: int, y: np.ndarray) -> np.ndarray:
        return y

    def error_observables(self, y: np.ndarray, phase: int):
        n = self.n
        # sigma (algebraic, sigma = -mu_f V/I) is left out: with strong noise I is rough
        if phase == STICK:
            return (y[n + 1],), self._scale_slip[:1]
        return (y[n + 1], y[n + 2]), self._scale_slip

    def max_step(self, phase: int) -> float:
        if phase == SLIP:
            return math.inf
        if not self._perturbed:
            return math.inf  # rho = 1 exactly (no noise): nothing can grow
        rate = self.leading_growth_rate()
        return self.growth_step / rate if rate > 0 else math.inf


def run_pde(
    params: ContinuumParameters,
    noise: Noise,
    *,
    t_end: float,
    dy: float = DEFAULT_DY,
    control: StepControl = DEFAULT_CONTROL,
    seed: int = 0,
    profile_interval: float = 0.5,
    initial: dict | None = None,
    progress=None,
    reaction: Reaction = EQ2,
) -> Run:
    """Integrate Eqs. 1–6 from the stuck, unloaded state (rho = 1, Delta = V = 0) to t_end.

    Parameters
    ----------
    params : ContinuumParameters
        The physics.
    noise : Noise
        The perturbation of rho (a rate per unit time).
    t_end : float
        End time (units sqrt(d_p/g)).
    dy : float
        Grid spacing of Eq. 2 (units d_p).
    control : StepControl
        Fixed or adaptive time steps. Adaptive (the default): the local error of Delta and V
        is held to ``rtol`` relative; in stick the growth rule of
        :class:`ImplicitGLPlate` (with growth_step = (4.5 rtol)^(1/3), the step at which
        BDF2's error on a growing mode is about rtol) and ``h_max`` bound the step.
    seed : int
        Seed of the noise.
    profile_interval : float
        Time between stored profiles rho(y), v(y).
    initial : dict, optional
        Start from this state at t = 0 instead: ``rho`` (on the grid of ``dy``), ``Delta``,
        ``V``, as in a run's ``final_state``; it starts in slip if |V| >= V_tr, or if the
        layer cannot hold the spring (Eq. 6 gives |V| >= V_tr), then at that V.
    progress : callable, optional
        Called as ``progress(t, t_end)`` from time to time.
    reaction : Reaction
        The local term of Eq. 2 (default: Eq. 2 itself); the run carries its model name and
        parameters.

    Returns
    -------
    Run
        Time series at every step (with ``rho_surface``, rho at the plate) and profiles, in
        the common run format.
    """
    raise_problems(
        [
            positive("t_end", t_end),
            in_range("dy", dy, 0.0, params.Ly / 4, low_open=True),
            positive("profile_interval", profile_interval),
        ]
    )
    grid = DepthGrid.uniform(params.Ly, dy)
    system = ImplicitGLPlate(
        params, grid, growth_step=(4.5 * control.rtol) ** (1.0 / 3.0), reaction=reaction
    )
    rng = np.random.default_rng(seed)
    recorder = Recorder(grid.y, profile_interval, extra=("rho_surface",))

    def record(t: float, y: np.ndarray, phase: int) -> None:
        rho, sigma, Delta, V = system.unpack(y)
        recorder.add_point(t, Delta, V, sigma, phase, rho[0])
        if recorder.wants_profile(t):
            recorder.add_profile(t, rho, velocity_profile(rho, sigma, grid, params.mu_f, params.q))

    if initial is None:
        y0, phase = system.pack(np.ones(grid.size), 0.0, 0.0, 0.0), STICK
    else:
        rho0, Delta0, V_start = initial["rho"], float(initial["Delta"]), float(initial["V"])
        if np.shape(rho0) != grid.y.shape:
            raise ValueError(f"initial rho has {np.size(rho0)} nodes, the grid {grid.size}")
        rho0 = np.minimum(rho0, 1.0)
        fluidity = fluidity_integral(rho0, grid, params.q)
        if abs(V_start) < params.V_tr:  # held (Eq. 6), unless the layer cannot hold the spring
            V_start = held_velocity(Delta0, fluidity, params.kappa, params.mu_f)
        phase = SLIP if abs(V_start) >= params.V_tr else STICK
        sigma0 = (
            -params.kappa * Delta0
            if phase == STICK
            else -params.mu_f * V_start / max(fluidity, 1e-300)
        )
        y0 = system.pack(rho0, sigma0, Delta0, V_start)
    record(0.0, y0, phase)
    wall = time.perf_counter()
    _, y_end, _, stats = integrate(
        system,
        y0,
        phase,
        0.0,
        t_end,
        control,
        record,
        forcing=lambda h: rng.random(grid.size) * (noise.rate * h),
        progress=progress,
    )
    wall = time.perf_counter() - wall
    settings = {
        "dy": grid.dy,
        "t_end": t_end,
        "profile_interval": profile_interval,
        **control.as_dict(),
    }
    run = recorder.to_run(
        model=reaction.model,
        parameters={**params.as_dict(), **reaction.parameters, **noise.as_dict(), **settings},
        seed=seed,
        V0=params.V0,
        kappa=params.kappa,
        wall_time=wall,
        extra_attrs={"n_steps": stats.steps, "n_rejected": stats.rejected},
    )
    rho_end, _, Delta_end, V_end = system.unpack(y_end)
    run.final_state = {"rho": rho_end.copy(), "Delta": Delta_end, "V": V_end}
    return run
