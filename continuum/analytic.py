r"""Closed-form results of the theory: the front (Eqs. 7–9), C0 and C1, and Eq. 10.

Derivations (the README lists where they differ from the printed paper):

**Front, Eq. 8.** With the roots of Eq. 7 equally spaced, rho_2 = (2 rho_* + 1)/3 and
rho_1 = (4 rho_* - 1)/3, the cubic part of Eq. 7 has the standing front
rho = rho_1 + (1 - rho_1)/2 (1 - tanh[k (y + xi)]), k = (1 - rho_1)/sqrt(8 D).

**Eq. 9.** Multiplying Eq. 7 by the front's slope and integrating over y (solvability), the
remaining term -(rho - 1) h(delta) with h = rho_*^2 e^{-A(delta^2 - delta_*^2)} - rho_1 rho_2
moves the front at  eps xi' int R'^2 = -h int R'(1 - R);  with int R'^2 = (1 - rho_1)^2 k/3
and int R'(1 - R) = -(1 - rho_1)^2/2 this is  xi' = -3 sqrt(2D) h/(eps (1 - rho_1)).
With rho_*^2 - rho_1 rho_2 = (1 - rho_*)^2/9 and e^{-x} ~ 1 - x,
h ~ (1 - rho_*)^2/9 - rho_*^2 A (delta^2 - delta_*^2), which gives

    xi' = C0 sigma^2 (1 - 2 xi/m) - C1,
    C0 = 3 rho_*^2 A sqrt(2D) / (eps m^2 (1 - rho_1)),
    C1 = [(1 - rho_*)^2 + 9 rho_*^2 A delta_*^2] sqrt(2D) / (3 eps (1 - rho_1)),

using delta at the front, sigma^2/(m + xi)^2 ~ sigma^2/m^2 (1 - 2 xi/m). The printed C0 and
C1 survive this derivation (12.65 and 326.4 for the paper's parameters).

**Eq. 10.** In a slip at constant stress sigma_slip, Eq. 1 for u = Delta - sigma_slip/kappa
is u'' = -omega^2 u with u(0) = (sigma_max - sigma_slip)/kappa, u'(0) = V0, so
V = V0 (1 - cos wt) + omega u(0) sin wt. V returns to 0 when tan(wt/2) = -omega u(0)/V0:

    T_slip = (2/omega) [pi - arctan(omega (sigma_max - sigma_slip) / (kappa V0))].

The printed form (2/omega) arctan(...) is the complement: it also tends to pi/omega as
V0 -> 0 and gives about 8 at V0 = 0.01, but it is shorter than pi/omega where the pulled
spring must make the slip longer, and it tends to 0 instead of 2 pi/omega as
sigma_max -> sigma_slip.
"""

from __future__ import annotations

import math

import numpy as np

from stickslip.continuum.order_parameter import bistability_edge
from stickslip.continuum.parameters import ContinuumParameters


def fluid_root_equal_spacing(p: ContinuumParameters) -> float:
    """rho_1 = (4 rho_* - 1)/3, the fluid root when the roots are equally spaced (Eq. 8)."""
    return (4.0 * p.rho_star - 1.0) / 3.0


def front_profile(y: np.ndarray, xi: float, p: ContinuumParameters) -> np.ndarray:
    """The front of Eq. 8: fluid rho_1 above depth xi, solid 1 below."""
    rho1 = fluid_root_equal_spacing(p)
    k = (1.0 - rho1) / math.sqrt(8.0 * p.D)
    return rho1 + 0.5 * (1.0 - rho1) * (1.0 - np.tanh(k * (y + xi)))


def front_constants(p: ContinuumParameters) -> tuple[float, float]:
    """C0 and C1 of Eq. 9, from the GL parameters and m."""
    rho1 = fluid_root_equal_spacing(p)
    root = math.sqrt(2.0 * p.D)
    C0 = 3.0 * p.rho_star**2 * p.A * root / (p.eps * p.m**2 * (1.0 - rho1))
    C1 = (
        ((1.0 - p.rho_star) ** 2 + 9.0 * p.rho_star**2 * p.A * p.delta_star**2)
        * root
        / (3.0 * p.eps * (1.0 - rho1))
    )
    return C0, C1


def slip_stress(p: ContinuumParameters) -> float:
    """|sigma_slip| = sqrt(C1/C0): the stress at which a thin front stands still (Eq. 9)."""
    C0, C1 = front_constants(p)
    return math.sqrt(C1 / C0)


def slip_duration(sigma_max: float, sigma_slip: float, p: ContinuumParameters) -> float:
    """T_slip of Eq. 10 as derived (module docstring); stresses as magnitudes.

    For V0 = 0 it is pi/omega.
    """
    w = p.omega
    if p.V0 == 0:
        return math.pi / w
    return 2.0 / w * (math.pi - math.atan(w * (sigma_max - sigma_slip) / (p.kappa * p.V0)))


def slip_duration_as_printed(sigma_max: float, sigma_slip: float, p: ContinuumParameters) -> float:
    """T_slip as printed in the paper's Eq. 10 (kept to show the difference)."""
    w = p.omega
    return 2.0 / w * math.atan(w * (sigma_max - sigma_slip) / (p.kappa * p.V0))


def summary(p: ContinuumParameters) -> dict[str, float]:
    """The constants of the theory for parameters ``p``, all computed."""
    C0, C1 = front_constants(p)
    rho1 = fluid_root_equal_spacing(p)
    return {
        "C0": C0,
        "C1": C1,
        "rho_1": rho1,
        "rho_2": (2.0 * p.rho_star + 1.0) / 3.0,
        "sigma_slip": math.sqrt(C1 / C0),
        "delta_slip": math.sqrt(C1 / C0) / p.m,
        "delta_bistable_edge": bistability_edge(p),
        "delta_linear_growth_edge": math.sqrt(
            p.delta_star**2 + (1 - p.rho_star) ** 2 / (p.rho_star**2 * p.A)
        ),
        "omega": p.omega,
        "pi_over_omega": math.pi / p.omega,
    }
