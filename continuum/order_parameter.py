r"""The Ginzburg-Landau equation for the order parameter, Eq. 2, and its discretisation.

.. math::

    \epsilon \partial_t\rho = D\partial_y^2\rho - f(\rho, \delta),

    f(\rho, \delta) = (\rho - 1)(\rho^2 - 2\rho_*\rho + \rho_*^2 e^{-A(\delta^2-\delta_*^2)})

on y in [-Ly, 0] with no-flux ends, driven by the local stress ratio
delta(y) = -sigma / (m - y) (shear over normal stress; the normal stress grows with depth).
rho = 1 is the solid, the smaller root rho_1 of the quadratic the fluid.

The grid is vertex centred: nodes y_j = -j dy, j = 0..N-1, with y_0 = 0 the plate and
y_{N-1} = -Ly; the no-flux ends use mirror ghost nodes, and integrals use the trapezoid rule
(both second order in dy).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from stickslip.continuum.parameters import ContinuumParameters
from stickslip.core.validation import in_range, positive, raise_problems

DEFAULT_DY = 0.1
"""The default grid spacing of Eq. 2 [d_p] (the trade table: the period to 1.5e-4 with
rtol 1e-5)."""


def stress_ratio(sigma: float, m: float, y: np.ndarray) -> np.ndarray:
    """delta(y) = -sigma/(m - y), the local ratio of shear to normal stress (Eq. 2)."""
    return -sigma / (m - y)


def _exp_factor(delta: np.ndarray | float, p: ContinuumParameters):
    return np.exp(-p.A * (np.square(delta) - p.delta_star**2))


def reaction(rho: np.ndarray, delta: np.ndarray, p: ContinuumParameters) -> np.ndarray:
    """f(rho, delta) of Eq. 2, the local part of the right-hand side (with a minus sign)."""
    return (rho - 1.0) * (
        rho * rho - 2.0 * p.rho_star * rho + p.rho_star**2 * _exp_factor(delta, p)
    )


def reaction_with_derivatives(rho: np.ndarray, delta: np.ndarray, p: ContinuumParameters):
    """f(rho, delta) of Eq. 2 with its partial derivatives df/drho and df/ddelta."""
    e = p.rho_star**2 * _exp_factor(delta, p)
    shifted = rho - p.rho_star
    quad = shifted * shifted + (e - p.rho_star**2)
    deficit = rho - 1.0
    f = deficit * quad
    df_drho = quad + 2.0 * deficit * shifted
    df_ddelta = (-2.0 * p.A) * (deficit * e) * delta
    return f, df_drho, df_ddelta


@dataclass(frozen=True)
class Reaction:
    """The local term f(rho, delta) of an order-parameter equation of the form of Eq. 2.

    Attributes
    ----------
    model : str
        The name runs with this term carry (the run file's ``model``).
    with_derivatives : callable
        ``with_derivatives(rho, delta, p)`` -> (f, df/drho, df/ddelta), arrays like ``rho``.
    parameters : dict
        The term's own parameters beyond :class:`ContinuumParameters`, stored with a run.
    """

    model: str
    with_derivatives: Callable[[np.ndarray, np.ndarray, ContinuumParameters], tuple]
    parameters: dict = field(default_factory=dict)


EQ2 = Reaction("pde", reaction_with_derivatives)
"""Eq. 2 as the paper prints it: the solid rho = 1 is a root at every delta."""


def fluid_roots(delta: float, p: ContinuumParameters) -> tuple[float, float]:
    """The roots rho_1 < rho_2 of the quadratic in Eq. 2 (nan where delta < delta_*).

    rho_1 is the stable fluid state; rho_2 the unstable one, which meets the solid rho = 1 at
    the upper end of bistability, :func:`bistability_edge`.
    """
    s = 1.0 - math.exp(-p.A * (delta**2 - p.delta_star**2))
    if s < 0:
        return math.nan, math.nan
    r = math.sqrt(s)
    return p.rho_star * (1 - r), p.rho_star * (1 + r)


def bistability_edge(p: ContinuumParameters) -> float:
    """delta above which the uniform solid rho = 1 is linearly unstable (rho_2 = 1).

    From df/drho(1) = (1 - rho_*)^2 - rho_*^2 (1 - e^{-A(delta^2 - delta_*^2)}) = 0, i.e.
    delta_c^2 = delta_*^2 + ln(rho_*^2 / (2 rho_* - 1)) / A  (0.2933 for the paper's values;
    the paper rounds the bistable window to 0.25 < delta < 0.3).
    """
    return math.sqrt(p.delta_star**2 + math.log(p.rho_star**2 / (2 * p.rho_star - 1)) / p.A)


@dataclass(frozen=True)
class DepthGrid:
    """Vertex-centred grid on y in [-Ly, 0] (node 0 at the plate) for Eq. 2.

    Attributes
    ----------
    y : ndarray
        Node depths, y_j = -j dy (units d_p).
    dy : float
        Node spacing, Ly/(N-1).
    weights : ndarray
        Trapezoid weights, so that ``weights @ g`` integrates g over [-Ly, 0].
    """

    y: np.ndarray
    dy: float
    weights: np.ndarray

    @classmethod
    def uniform(cls, Ly: float, dy: float) -> DepthGrid:
        """A grid of spacing close to ``dy`` (rounded so that Ly is a whole number of steps)."""
        raise_problems([positive("Ly", Ly), in_range("dy", dy, 0.0, Ly / 4, low_open=True)])
        n = int(round(Ly / dy)) + 1
        y = -np.linspace(0.0, Ly, n)
        h = Ly / (n - 1)
        w = np.full(n, h)
        w[0] = w[-1] = h / 2
        return cls(y=y, dy=h, weights=w)

    @property
    def size(self) -> int:
        return self.y.size

    def laplacian(self, rho: np.ndarray) -> np.ndarray:
        """d^2 rho/dy^2 with no-flux ends (mirror ghost nodes)."""
        out = np.empty_like(rho)
        out[1:-1] = rho[2:] - 2.0 * rho[1:-1] + rho[:-2]
        out[0] = 2.0 * (rho[1] - rho[0])
        out[-1] = 2.0 * (rho[-2] - rho[-1])
        return out / self.dy**2

    def laplacian_bands(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sub-, main and super-diagonal of the matrix of :meth:`laplacian`."""
        n = self.size
        c = 1.0 / self.dy**2
        lower = np.full(n - 1, c)
        upper = np.full(n - 1, c)
        upper[0] = lower[-1] = 2.0 * c
        return lower, np.full(n, -2.0 * c), upper

    def integrate(self, g: np.ndarray) -> float:
        """Trapezoid integral of g over [-Ly, 0]."""
        return float(self.weights @ g)

    def cumulative_from_bottom(self, g: np.ndarray) -> np.ndarray:
        """Integral of g from -Ly up to each node (trapezoid), used for v(y) from Eq. 3."""
        mid = 0.5 * (g[1:] + g[:-1]) * self.dy
        out = np.zeros_like(g)
        out[:-1] = np.cumsum(mid[::-1])[::-1]
        return out
