r"""A variant of Eq. 2 written by its roots: the measured fluid branch and saddle-nodes at the
measured edges.

Eq. 2's local term is a cubic with the solid root rho = 1 and the two roots of its quadratic,
whose places in delta all follow from rho_*, delta_* and A: the fluid root rho_1(delta), the
edge delta_* where it appears and the edge delta_c where the solid loses stability
(rho_1(delta_c) = 2 rho_* - 1). Where the MD's fluid branch and edges do not obey those ties,
no choice of the three constants follows all of them at once. This variant takes them as
they are measured:

.. math::

    \epsilon\partial_t\rho = D\partial_y^2\rho - f(\rho, \delta), \qquad
    f = (\rho - 1)\left[(\rho - c(\delta))^2 - h(\delta)\,|h(\delta)|\right],

    c = \frac{\rho_1 + \rho_2}{2}, \qquad h = \frac{\rho_2 - \rho_1}{2},

so that above the freeze edge delta_f the roots are rho_1 < rho_2 < 1, with

* rho_1(delta) = rho_0 - s delta, the fluid branch as measured (the linear form of
  :func:`stickslip.analysis.calibration.compare_forms`, ``fluid_rho0`` and ``fluid_slope``);
* rho_2(delta) = rho_1(delta_f) + (1 - rho_1(delta_f)) (delta - delta_f)/(delta_y - delta_f),
  the unstable root, meeting the fluid root at the freeze edge delta_f (``freeze_edge``: the
  fluid and the unstable state merge and vanish, a saddle-node) and the solid at the yield
  edge delta_y (``yield_edge``: past it rho_2 > 1 and the solid is unstable).

h is linear in delta and changes sign at delta_f, so below it h|h| < 0: no root but the
solid, which is stable (f_rho(1) = (1 - c)^2 - h|h| > 0). Between the edges both the fluid
(f_rho(rho_1) = 2 (1 - rho_1) h > 0) and the solid ((1 - rho_1)(1 - rho_2) > 0) are stable;
above delta_y only the fluid. f is continuously differentiable in rho and delta.

The other constants (D, eps, mu_f, q, and rho_*, delta_*, A, which this term does not use)
are the :class:`~stickslip.continuum.parameters.ContinuumParameters`'.
"""

from __future__ import annotations

import numpy as np

from stickslip.continuum.order_parameter import Reaction
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import run_pde
from stickslip.continuum.sliding import SteadySliding, stability_threshold, steady_sliding
from stickslip.core.runformat import Run
from stickslip.core.validation import in_range, raise_problems

MODEL = "pde-roots"
FLUID_RHO0 = 0.95
"""Default rho_0 of the fluid branch rho_1 = rho_0 - s delta (the MD cell's, at 1e-9)."""
FLUID_SLOPE = 0.1
"""Default slope s of the fluid branch."""
FREEZE_EDGE = 0.275
"""Default freeze edge delta_f (the MD cell's refreeze, at 1e-9)."""
YIELD_EDGE = 0.39
"""Default yield edge delta_y (the MD cell's failure, at 1e-9)."""


def roots_reaction(
    fluid_rho0: float = FLUID_RHO0,
    fluid_slope: float = FLUID_SLOPE,
    freeze_edge: float = FREEZE_EDGE,
    yield_edge: float = YIELD_EDGE,
) -> Reaction:
    """The local term of the module docstring, as the PDE and the sliding solver take it.

    Raises
    ------
    ParameterError
        Edges not 0 < delta_f < delta_y <= 2, or a fluid branch not inside (0, 1) at the
        edges.
    """
    raise_problems(
        [
            in_range("freeze_edge", freeze_edge, 0.0, 2.0, low_open=True),
            in_range("yield_edge", yield_edge, freeze_edge, 2.0, low_open=True),
            in_range("fluid_slope", fluid_slope, -10.0, 10.0),
            in_range(
                "fluid branch at the freeze edge",
                fluid_rho0 - fluid_slope * freeze_edge,
                0,
                1,
                low_open=True,
                high_open=True,
            ),
            in_range(
                "fluid branch at the yield edge",
                fluid_rho0 - fluid_slope * yield_edge,
                0,
                1,
                low_open=True,
                high_open=True,
            ),
        ]
    )
    r1_freeze = fluid_rho0 - fluid_slope * freeze_edge
    rise = (1.0 - r1_freeze) / (yield_edge - freeze_edge)  # d rho_2 / d delta
    dc = 0.5 * (rise - fluid_slope)
    dh = 0.5 * (rise + fluid_slope)

    def with_derivatives(rho, delta, p: ContinuumParameters):
        r1 = fluid_rho0 - fluid_slope * delta
        r2 = r1_freeze + rise * (delta - freeze_edge)
        c, h = 0.5 * (r1 + r2), 0.5 * (r2 - r1)
        s = h * np.abs(h)
        shifted = rho - c
        quad = shifted * shifted - s
        deficit = rho - 1.0
        f = deficit * quad
        f_rho = quad + 2.0 * deficit * shifted
        f_delta = deficit * (-2.0 * shifted * dc - 2.0 * np.abs(h) * dh)
        return f, f_rho, f_delta

    settings = {
        "fluid_rho0": float(fluid_rho0),
        "fluid_slope": float(fluid_slope),
        "freeze_edge": float(freeze_edge),
        "yield_edge": float(yield_edge),
    }
    return Reaction(MODEL, with_derivatives, settings)


def run_pde_roots(
    params: ContinuumParameters,
    noise: Noise,
    *,
    fluid_rho0: float = FLUID_RHO0,
    fluid_slope: float = FLUID_SLOPE,
    freeze_edge: float = FREEZE_EDGE,
    yield_edge: float = YIELD_EDGE,
    **settings,
) -> Run:
    """Eqs. 1, 3-6 with the order-parameter equation of the module docstring; ``settings`` as
    :func:`stickslip.continuum.pde.run_pde` takes them. The run's model is ``pde-roots`` and
    its parameters carry the four of the term."""
    term = roots_reaction(fluid_rho0, fluid_slope, freeze_edge, yield_edge)
    return run_pde(params, noise, reaction=term, **settings)


def roots_sliding(params: ContinuumParameters, dy: float, **term) -> SteadySliding:
    """The variant's steady sliding (:func:`stickslip.continuum.sliding.steady_sliding`)."""
    return steady_sliding(params, dy, reaction=roots_reaction(**term))


def roots_threshold(params: ContinuumParameters, **term) -> float:
    """The V0 above which the variant's steady sliding is linearly stable."""
    return stability_threshold(params, reaction=roots_reaction(**term))
