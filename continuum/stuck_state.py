r"""Linear stability of the stuck state rho = 1 under the depth-dependent stress ratio.

Perturbations u = 1 - rho of the solid obey the linearised Eq. 2,

.. math::

    \epsilon \dot u = D u'' - f_\rho(1, \delta(y))\,u, \qquad
    f_\rho(1, \delta) = (1-\rho_*)^2 - \rho_*^2\left(1 - e^{-A(\delta^2-\delta_*^2)}\right),

with no-flux ends and delta(y) = delta_0 m/(m - y), delta_0 = |sigma|/m the stress ratio at
the plate. Without diffusion and depth dependence, rho = 1 loses stability at the bistable
edge delta_c (:func:`stickslip.continuum.order_parameter.bistability_edge`); here only a layer near
the surface is past delta_c, and diffusion into the stable depth raises the threshold.
The threshold delta_0 at which the leading eigenvalue crosses zero is the lowest stress
ratio at which a slip can start; a slip onset in the PDE lies above it by the time the
perturbation needs to grow from the noise.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dstebz
from scipy.optimize import brentq

from stickslip.continuum.order_parameter import (
    DepthGrid,
    bistability_edge,
    reaction_with_derivatives,
)
from stickslip.continuum.parameters import ContinuumParameters


def stuck_growth_rate(delta0: float, p: ContinuumParameters, dy: float = 0.05) -> float:
    """Largest growth rate of perturbations of rho = 1 at |sigma|/m = delta0.

    Units: 1/sqrt(d_p/g).
    """
    grid = DepthGrid.uniform(p.Ly, dy)
    delta = delta0 * p.m / (p.m - grid.y)
    _, f_rho, _ = reaction_with_derivatives(np.ones(grid.size), delta, p)
    lower, diag, upper = grid.laplacian_bands()
    d = (p.D * diag - f_rho) / p.eps
    e = p.D * np.sqrt(lower * upper) / p.eps
    _, w, _, _, _ = dstebz(d, e, 3, 0.0, 0.0, grid.size, grid.size, 1e-10, "E")
    return float(w[0])


def stuck_threshold(p: ContinuumParameters, dy: float = 0.05) -> float:
    """delta_0 = |sigma|/m above which the stuck state is linearly unstable."""
    lo = bistability_edge(p)
    hi = lo
    while stuck_growth_rate(hi, p, dy) <= 0:
        hi += 0.05
    return brentq(lambda d: stuck_growth_rate(d, p, dy), lo, hi, xtol=1e-10)
