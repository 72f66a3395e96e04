r"""The plate, its spring and the constitutive relation: Eqs. 1 and 3–6.

Sign conventions (all quantities per unit plate length, the paper's units):

* x is the plate position from its start, V = dx/dt.
* Delta = V0 t - x is the spring deflection, positive when the spring pulls the plate forward;
  F = kappa Delta is the spring force on the plate (the paper's Delta = sigma/kappa and
  F = K(x - V0 t - x0) carry the opposite sign; we keep both positive in the loaded state).
* sigma < 0 is the yx shear stress the layer puts on the plate, resisting forward motion.

Equations:

* Eq. 1 (slip): m dV/dt = sigma + kappa Delta,  dDelta/dt = V0 - V.
* Eq. 5 (stick, plate inertia dropped): 0 = sigma + kappa Delta, i.e. sigma = -kappa Delta.
  The paper prints sigma = -kappa (x - V0 t - x0) = +kappa Delta, which would make sigma
  positive, the plate move backwards (Eq. 6) and contradict Eq. 1 with m = 0; we use the
  sign that follows from Eq. 1.
* Eqs. 3, 4, 6: sigma I(rho) = -mu_f V with the fluidity integral
  I(rho) = int_{-Ly}^0 (1 - rho)^q dy. In slip it gives sigma from V (Eq. 4), in stick V from
  sigma (Eq. 6): one relation used both ways.

The switch: the model is in stick while |V| < V_tr and goes to slip when V (from Eq. 6) reaches
V_tr either way; it returns to stick when V (from Eq. 1) is below V_tr in size and so is the
velocity the layer would hold the plate at, V_held = kappa Delta I / mu_f (Eq. 6 at the
current state). The paper's rule (V crossing V_tr) is this one for a forward slip that ends
as the layer refreezes (there V_held < V < V_tr). The second condition matters where a slip
overshoots: the plate slows through V_tr on a still fluid layer with the spring compressed,
and it reverses under inertia (Eq. 1) instead of jumping to the backward creep of Eq. 6
(tens of V0 at the box's stiff, fast corner), which would create the kinetic energy
m V_held^2/2 from nothing; a stuck plate that the compressed spring pushes back at V_tr slips
backwards under Eq. 1 in the same way.
"""

from __future__ import annotations

import numpy as np

from stickslip.continuum.order_parameter import DepthGrid

STICK = 0
SLIP = 1


def solid_deficit(rho: np.ndarray) -> np.ndarray:
    """1 - rho, clipped at 0: the noise only lowers rho, and rho > 1 carries no flow."""
    return np.maximum(1.0 - rho, 0.0)


def fluidity_integral(rho: np.ndarray, grid: DepthGrid, q: float) -> float:
    """I(rho) = int (1 - rho)^q dy over the layer (Eqs. 4 and 6)."""
    return grid.integrate(solid_deficit(rho) ** q)


def fluidity_integral_gradient(rho: np.ndarray, grid: DepthGrid, q: float) -> np.ndarray:
    """dI/drho_j for the trapezoid form of :func:`fluidity_integral`."""
    return -q * grid.weights * solid_deficit(rho) ** (q - 1.0)


def velocity_profile(
    rho: np.ndarray, sigma: float, grid: DepthGrid, mu_f: float, q: float
) -> np.ndarray:
    """v(y) from Eq. 3, mu_f dv/dy = -sigma (1 - rho)^q, with no slip v(-Ly) = 0."""
    return -sigma / mu_f * grid.cumulative_from_bottom(solid_deficit(rho) ** q)


def held_velocity(Delta: float, fluidity: float, kappa: float, mu_f: float) -> float:
    """V_held = kappa Delta I / mu_f: the velocity at which the layer holds the plate with
    the spring at Delta and the plate's inertia dropped (Eqs. 5, 6)."""
    return kappa * Delta * fluidity / mu_f


def stick_switch_value(V: float, V_tr: float) -> float:
    """|V| - V_tr in stick (V from Eq. 6): it turns positive when the plate slips, either way
    (see the module doc)."""
    return abs(V) - V_tr


def slip_switch_value(V: float, V_held: float, V_tr: float) -> float:
    """max(|V|, |V_held|) - V_tr in slip (V from Eq. 1, V_held from :func:`held_velocity`):
    it turns negative when the plate sticks (see the module doc)."""
    return max(abs(V), abs(V_held)) - V_tr


def phase_after_switch(phase: int) -> int:
    """The phase after a switch: stick <-> slip."""
    return SLIP if phase == STICK else STICK
