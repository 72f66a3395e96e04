r"""The paper's footnote variant of Eq. 2: a solid that fluidises without noise.

In Eq. 2 the solid rho = 1 is a root at every delta, and above the bistable window it is an
unstable fixed point that rho leaves only when perturbed: hence the paper's noise. Its
footnote describes a modified equation in which the solid root leaves rho = 1 and merges
with the unstable root through a saddle-node bifurcation near delta = 0.3, "so the granular
layer fluidizes and the plate slips rapidly after the control parameter exceeds the
critical bifurcation value", and which stick-slips without noise. It gives no formula; the
one used here is

.. math::

    f_\beta(\rho, \delta) = (\rho - 1)(\rho^2 - 2\rho_*\rho + \rho_*^2 e^{-A(\delta^2-\delta_*^2)})
    + \beta\, w(\rho), \qquad w(\rho) = \left(\frac{\max(\rho - \rho_*, 0)}{1 - \rho_*}\right)^3,

with :math:`\epsilon\partial_t\rho = D\partial_y^2\rho - f_\beta`, as Eq. 2. Its roots:

* the fluid root rho_1 is Eq. 2's exactly: rho_1 <= rho_* at every delta, where w = 0;
* the solid root sits just below 1, 1 - rho_s ~ beta / [(1 - rho_*)^2 + rho_*^2 (e - 1)]
  (e the exponential; 7e-5 at delta = 0, 6e-4 at delta_* for beta = 1e-4): the solid creeps
  a little under load (Eq. 6), far below V_tr;
* above delta_* the unstable root rho_2 (Eq. 2's, shifted by beta w) and the solid root
  approach each other and vanish together at the saddle-node delta_sn
  (:func:`saddle_node`): 0.2876 for beta = 1e-4 at the paper's constants, below Eq. 2's
  edge 0.2933, to which it tends as beta -> 0 (0.2914 at beta = 1e-5, 0.2781 at 1e-3).

Past delta_sn no solid state is left at the surface, so the layer fluidises from there and
the plate slips with ``noise = 0``, where Eq. 2 freezes. w is twice continuously
differentiable (Newton's method converges as for Eq. 2). ``solid_shift`` is beta.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from stickslip.continuum.order_parameter import Reaction, reaction_with_derivatives
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import run_pde
from stickslip.core.runformat import Run
from stickslip.core.validation import in_range, raise_problems

MODEL = "pde-saddle-node"
SOLID_SHIFT = 1e-4
"""beta: f(1) = beta, the solid root's shift below 1 (the saddle-node at delta = 0.2876)."""


def shifted_reaction(rho, delta, p: ContinuumParameters, solid_shift: float):
    """f_beta(rho, delta) with its partial derivatives df/drho and df/ddelta."""
    f, f_rho, f_delta = reaction_with_derivatives(rho, delta, p)
    scale = 1.0 / (1.0 - p.rho_star)
    above = np.maximum(rho - p.rho_star, 0.0) * scale
    f = f + solid_shift * above**3
    f_rho = f_rho + (3.0 * solid_shift * scale) * above**2
    return f, f_rho, f_delta


def reaction(solid_shift: float = SOLID_SHIFT) -> Reaction:
    """The footnote's local term with ``solid_shift`` = beta, as the PDE takes it."""
    raise_problems([in_range("solid_shift", solid_shift, 0.0, 0.01, low_open=True)])

    def with_derivatives(rho, delta, p):
        return shifted_reaction(rho, delta, p, solid_shift)

    return Reaction(MODEL, with_derivatives, {"solid_shift": float(solid_shift)})


def solid_root(delta: float, p: ContinuumParameters, solid_shift: float = SOLID_SHIFT) -> float:
    """The solid root rho_s(delta) < 1 of f_beta, or nan above the saddle-node."""
    rho = np.linspace(p.rho_star, 1.0, 20001)
    f = shifted_reaction(rho, np.full_like(rho, delta), p, solid_shift)[0]
    change = np.nonzero(np.sign(f[1:]) != np.sign(f[:-1]))[0]
    if len(change) == 0:
        return math.nan
    k = change[-1]

    def g(r):
        return float(shifted_reaction(np.array([r]), np.array([delta]), p, solid_shift)[0][0])

    return brentq(g, rho[k], rho[k + 1], xtol=1e-14)


def saddle_node(p: ContinuumParameters, solid_shift: float = SOLID_SHIFT) -> tuple[float, float]:
    """(delta_sn, rho_sn): where the solid and the unstable root meet and vanish."""
    low, high = p.delta_star, 1.0
    if math.isnan(solid_root(low, p, solid_shift)) or not math.isnan(solid_root(high, p)):
        raise ValueError(f"solid_shift = {solid_shift:g}: no saddle-node in [delta_*, 1]")
    for _ in range(50):  # bisection on the existence of the solid root
        mid = 0.5 * (low + high)
        low, high = (mid, high) if not math.isnan(solid_root(mid, p, solid_shift)) else (low, mid)
    rho = solid_root(low, p, solid_shift)
    return low, rho


def run_pde_saddle_node(
    params: ContinuumParameters, noise: Noise, *, solid_shift: float = SOLID_SHIFT, **settings
) -> Run:
    """Eqs. 1, 3–6 with the footnote's order-parameter equation; ``settings`` as
    :func:`stickslip.continuum.pde.run_pde` takes them. The run's model is
    ``pde-saddle-node`` and its parameters carry ``solid_shift``."""
    return run_pde(params, noise, reaction=reaction(solid_shift), **settings)
