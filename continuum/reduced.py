r"""The reduced front model: the plate (Eq. 1) and the depth xi of the fluidised layer (Eq. 9).

The layer is a front of the form of Eq. 8 at depth xi(t), fluid (rho = rho_1) above it. Its
motion follows from the solvability condition of Eq. 7 (see :mod:`stickslip.continuum.analytic`):

.. math::

    \dot\xi = C_0\sigma^2(1 - 2\xi/m) - C_1 \qquad (\xi \ge \xi_c,\ \text{Eq. 9})

and, for a layer thinner than the cut-off xi_c, where a front does not exist yet, by the
growth of the most unstable linear perturbation of the solid,

.. math::

    \dot\xi = \lambda(\sigma)\,\xi + \nu, \qquad
    \lambda = [\rho_*^2 A(\sigma^2/m^2 - \delta_*^2) - (1-\rho_*)^2]/\epsilon \quad (\xi < \xi_c).

nu is the noise: the mean rate rate/2 at which the paper's noise lowers rho, so that xi in
the linear regime is the solid's deficit 1 - rho (its floor nu/|lambda| equals the PDE's
floor eps (rate/2)/f'(1)). Without noise xi stays at 0 and the plate never slips, as in the
PDE. xi is continuous at xi_c.

The stress follows from Eq. 4 with the front profile: the fluid layer of depth xi carries
int (1-rho)^q dy = (1-rho_1)^q xi, so

.. math::

    \sigma = -\mu_f V / ((1-\rho_1)^q\,\xi),

not the printed sigma = -mu_f V [(1-rho_1) xi]^{-q}, whose exponent on xi does not follow from
Eq. 4 (tested in ``tests/continuum/test_analytic.py``). Stick and slip and their switch at
V_tr are as in the PDE (:mod:`stickslip.continuum.plate`): in stick sigma = -kappa Delta and V from
the
same relation.

The state vector is ``[Delta, V, z, sigma]`` with z = ln xi in the linear regime (where xi
grows or decays exponentially) and z = xi at the front (where xi changes at a bounded
rate); the mode is (phase, regime) with regime 0 linear, 1 front.
"""

from __future__ import annotations

import math
import time

from stickslip.continuum.analytic import fluid_root_equal_spacing, front_constants
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.plate import SLIP, STICK
from stickslip.continuum.recording import Recorder
from stickslip.continuum.reduced_steps import DEFAULT_ORDER, FRONT, LINEAR, integrate_reduced
from stickslip.continuum.stepping import StepControl
from stickslip.core.runformat import Run
from stickslip.core.validation import in_range, one_of, positive, raise_problems

DEFAULT_XI_C = 1e-2
# the first step after a switch is error-controlled (continuum.reduced_steps), so it may try long
DEFAULT_CONTROL = StepControl(rtol=1e-4, h_max=50.0, h_restart=1e-2)


class ReducedFrontModel:
    """Eqs. 1 and 9: their constants, states and validation (stepped by
    :func:`stickslip.continuum.reduced_steps.integrate_reduced`).

    Parameters
    ----------
    params : ContinuumParameters
        The physics (the GL parameters enter through C0, C1 and lambda).
    noise_rate : float
        The PDE's noise rate; nu = noise_rate / 2 feeds the linear regime.
    xi_c : float
        Cut-off between the linear regime and the front (units d_p).
    """

    def __init__(self, params: ContinuumParameters, noise_rate: float, xi_c: float = DEFAULT_XI_C):
        self.p = params
        self.nu = 0.5 * noise_rate
        self.C0, self.C1 = front_constants(params)
        self._lam_a = params.rho_star**2 * params.A / params.eps
        self._lam_b = (
            params.rho_star**2 * params.A * params.delta_star**2 + (1 - params.rho_star) ** 2
        ) / params.eps
        raise_problems([in_range("xi_c", xi_c, 1e-12, params.m / 4)])
        raise_problems([self._cut_off_problem(xi_c)])
        self.xi_c = float(xi_c)
        rho1 = fluid_root_equal_spacing(params)
        self.fluidity = (1.0 - rho1) ** params.q  # int (1-rho)^q dy per unit depth of fluid
        # what each Newton iteration reads, unpacked once per step
        self.step_constants = (
            params.kappa,
            params.mu_f,
            params.m,
            params.V0,
            params.V_tr,
            self.fluidity,
            self.nu,
            self.C0,
            self.C1,
            self._lam_a / params.m**2,
            self._lam_b,
        )

    def _cut_off_problem(self, xi_c: float) -> str | None:
        """Why xi_c cannot separate the two regimes, or None.

        A front at depth xi_c shrinks (Eq. 9) below the stress
        sigma_c = sqrt(C1 / (C0 (1 - 2 xi_c/m))). If the linear regime grew there at some
        |sigma| < sigma_c (lambda(sigma_c) >= 0, or the noise floor nu/|lambda(sigma_c)|
        reaching xi_c), xi would switch between the two laws without end: the cut-off must
        lie below the depth where lambda(sigma_c) = 0 and at least 10 noise floors up.
        """
        m = self.p.m
        sigma_c = math.sqrt(self.C1 / (self.C0 * (1.0 - 2.0 * xi_c / m)))
        lam_c = self.growth_rate(sigma_c)
        if lam_c >= 0:
            # lambda(sigma_c) = 0 where 1 - 2 xi/m = C1 lam_a / (C0 lam_b m^2)
            xi_max = 0.5 * m * (1.0 - self.C1 * self._lam_a / (self.C0 * self._lam_b * m**2))
            return (
                f"xi_c = {xi_c:g}: a front this deep needs a stress above the solid's "
                f"instability (valid range: xi_c < {max(xi_max, 0.0):.4g} for m = {m:g})"
            )
        floor = self.nu / -lam_c
        if xi_c < 10 * floor:
            return (
                f"xi_c = {xi_c:g}: below 10 noise floors nu/|lambda| = {10 * floor:.4g} "
                "(the two regimes would alternate without end; raise xi_c or lower the noise)"
            )
        return None

    def growth_rate(self, sigma: float) -> float:
        """lambda(sigma), the paper's growth rate of small perturbations of rho = 1."""
        return self._lam_a * (sigma / self.p.m) ** 2 - self._lam_b

    def initial_state(self) -> tuple[tuple, tuple[int, int]]:
        """Unloaded spring, plate at rest, xi at its noise floor nu/|lambda(0)|.

        Without noise xi = 0 exactly, held as z = ln xi = -1e300 (exp gives 0, and no finite
        growth moves it), so the model freezes as the PDE does.
        """
        floor = self.nu / -self.growth_rate(0.0)
        mode = (STICK, LINEAR if floor < self.xi_c else FRONT)
        z = (math.log(floor) if floor > 0 else -1e300) if mode[1] == LINEAR else floor
        return (0.0, 0.0, z, 0.0), mode

    def state_from(self, initial: dict) -> tuple[tuple, tuple[int, int]]:
        """The state vector and mode of ``initial`` (``Delta``, ``V``, ``xi``, as in a run's
        ``final_state``): the front regime if xi >= xi_c; slip if |V| >= V_tr, or if the layer
        cannot hold the spring (Eq. 6 gives |V| >= V_tr), which then slips at that V."""
        p = self.p
        Delta, V, xi = float(initial["Delta"]), float(initial["V"]), float(initial["xi"])
        raise_problems([in_range("initial xi", xi, 0.0, p.m / 2, low_open=True)])
        V_held = p.kappa * Delta * self.fluidity * xi / p.mu_f  # Eq. 6
        if abs(V) < p.V_tr:
            V = V_held
        mode = (SLIP if abs(V) >= p.V_tr else STICK, FRONT if xi >= self.xi_c else LINEAR)
        z = xi if mode[1] == FRONT else math.log(xi)
        if mode[0] == STICK:
            return (Delta, V, z, -p.kappa * Delta), mode
        return (Delta, V, z, -p.mu_f * V / (self.fluidity * xi)), mode

    def sliding_state(self) -> dict | None:
        """Steady sliding at V0: xi' = 0 in Eq. 9 with sigma = -mu_f V0/((1-rho_1)^q xi).

        C1 (1-rho_1)^{2q} xi^2 + (2 C0 mu_f^2 V0^2/m) xi - C0 mu_f^2 V0^2 = 0, the positive
        root; None if it lies below xi_c (no front to slide on).
        """
        p = self.p
        b = self.C0 * (p.mu_f * p.V0) ** 2
        a = self.C1 * self.fluidity**2
        xi = (-2 * b / p.m + math.sqrt((2 * b / p.m) ** 2 + 4 * a * b)) / (2 * a)
        if xi < self.xi_c:
            return None
        sigma = -p.mu_f * p.V0 / (self.fluidity * xi)
        return {"Delta": -sigma / p.kappa, "V": p.V0, "xi": xi}

    def depth(self, z: float, regime: int) -> float:
        """xi from the state variable z (ln xi in the linear regime, xi at the front)."""
        return math.exp(z) if regime == LINEAR else z


def run_reduced(
    params: ContinuumParameters,
    noise: Noise,
    *,
    t_end: float,
    xi_c: float = DEFAULT_XI_C,
    control: StepControl = DEFAULT_CONTROL,
    seed: int | None = None,
    initial: dict | None = None,
    progress=None,
    order: int = DEFAULT_ORDER,
) -> Run:
    """Integrate the reduced model (Eqs. 1, 9) from the unloaded, stuck state to t_end.

    The model is deterministic (the noise enters as its mean rate); ``seed`` is only stored.
    The series carry ``xi`` as an extra. ``initial`` (``Delta``, ``V``, ``xi``, as in a
    run's ``final_state``) starts from that state instead. ``order``: the highest BDF order
    of :func:`stickslip.continuum.reduced_steps.integrate_reduced` (3, or 2 as in the PDE).
    """
    raise_problems([positive("t_end", t_end), one_of("order", order, (2, 3))])
    system = ReducedFrontModel(params, noise.rate, xi_c)
    y0, mode = system.initial_state() if initial is None else system.state_from(initial)
    wall = time.perf_counter()
    _, y_end, mode_end, stats, rows = integrate_reduced(
        system, y0, mode, 0.0, t_end, control, progress=progress, order=order
    )
    recorder = Recorder(None, 1.0, extra=("xi",))
    recorder.add_rows(rows)
    wall = time.perf_counter() - wall
    run = recorder.to_run(
        model="reduced",
        parameters={
            **params.as_dict(),
            **noise.as_dict(),
            "xi_c": xi_c,
            "t_end": t_end,
            **control.as_dict(),
            "order": order,
        },
        seed=seed,
        V0=params.V0,
        kappa=params.kappa,
        wall_time=wall,
        extra_attrs={
            "n_steps": stats.steps,
            "n_rejected": stats.rejected,
            "C0": system.C0,
            "C1": system.C1,
        },
    )
    run.final_state = {"Delta": y_end[0], "V": y_end[1], "xi": system.depth(y_end[2], mode_end[1])}
    return run
