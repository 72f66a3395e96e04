"""The physical parameters of the continuum theory (Eqs. 1–6 and 9) and the noise.

Units are the paper's: lengths in grain diameters d_p, masses in grain masses m_p, times in
sqrt(d_p/g), so velocities are in sqrt(g d_p) (about 30 mm/s for the experiment's grains) and
stresses (forces per unit plate length) in m_p g / d_p.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from stickslip.core.paper import (
    NOISE_PER_STEP,
    NOISE_STEP,
    PLATE_MASS,
    PULLING_SPEED,
    SPRING_CONSTANT,
)
from stickslip.core.validation import (
    ParameterError,
    in_range,
    non_negative,
    positive,
    raise_problems,
)


@dataclass(frozen=True)
class ContinuumParameters:
    """Parameters of Eqs. 1–6, with the paper's values as defaults.

    Attributes
    ----------
    m : float
        Plate mass per unit length, m = M/L_x (Eq. 1). Units: m_p/d_p. Also the normal stress
        the plate puts on the layer, so p(y) = m - y (Eq. 2).
    kappa : float
        Spring constant per unit length, kappa = K/L_x (Eq. 1). Units: m_p g/d_p^2.
    V0 : float
        Pulling speed of the spring's far end (Eq. 1). Units: sqrt(g d_p).
    rho_star, delta_star, A, D, eps : float
        Ginzburg-Landau parameters of Eq. 2: rho_*, delta_*, A, D (units d_p^2) and the
        relaxation time epsilon (units sqrt(d_p/g)).
    mu_f : float
        Viscosity coefficient of the fluid part, Eq. 3. Units: m_p sqrt(g/d_p).
    q : float
        Exponent of the constitutive relation, Eq. 3.
    V_tr : float
        Plate velocity at which the model switches between stick (Eqs. 2, 5, 6) and slip
        (Eqs. 1, 2, 4). Units: sqrt(g d_p).
    Ly : float
        Depth of the layer modelled, y in [-Ly, 0] (Eq. 2). Units: d_p.
    """

    m: float = PLATE_MASS
    kappa: float = SPRING_CONSTANT
    V0: float = PULLING_SPEED
    rho_star: float = 0.6
    delta_star: float = 0.25
    A: float = 25.0
    D: float = 2.0
    eps: float = 0.02
    mu_f: float = 12.0
    q: float = 2.5
    V_tr: float = 1e-3
    Ly: float = 20.0

    def __post_init__(self) -> None:
        raise_problems(
            [
                positive("m", self.m),
                positive("kappa", self.kappa),
                non_negative("V0", self.V0),
                in_range("rho_star", self.rho_star, 0.5, 1.0, low_open=True, high_open=True),
                positive("delta_star", self.delta_star),
                positive("A", self.A),
                positive("D", self.D),
                positive("eps", self.eps),
                positive("mu_f", self.mu_f),
                in_range("q", self.q, 1.0, math.inf, high_open=True),
                positive("V_tr", self.V_tr),
                positive("Ly", self.Ly),
            ]
        )

    @property
    def omega(self) -> float:
        """Angular frequency of the plate on its spring, omega = sqrt(kappa/m) (Eq. 10)."""
        return math.sqrt(self.kappa / self.m)

    def replace(self, **changes: float) -> ContinuumParameters:
        """A copy with some parameters changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def valid(constants: dict) -> bool:
    """Whether ``constants`` (ContinuumParameters fields) make a valid parameter set (a draw
    of calibrated constants outside a range is drawn again)."""
    try:
        ContinuumParameters(**constants)
    except ParameterError:
        return False
    return True


@dataclass(frozen=True)
class Noise:
    """The perturbation subtracted from the order parameter to keep it off rho = 1.

    The paper subtracts a value drawn uniformly from [0, xi] at every node and every time
    step. Only the rate xi/dt enters the dynamics of the mean, so the noise is held here as a
    rate per unit time: a step of length h subtracts a value uniform in [0, rate*h].

    Attributes
    ----------
    rate : float
        Noise rate xi/dt. Units: 1/sqrt(d_p/g) (rho is dimensionless).
    per_step : float or None
        The paper's xi when the noise was given per step (``from_per_step``), else None.
    """

    rate: float
    per_step: float | None = None

    def __post_init__(self) -> None:
        raise_problems([non_negative("noise_rate", self.rate)])

    @classmethod
    def from_per_step(cls, xi: float, dt: float) -> Noise:
        """The paper's noise: xi per time step of length dt."""
        raise_problems([non_negative("noise", xi), positive("dt", dt)])
        return cls(rate=xi / dt, per_step=xi)

    @classmethod
    def paper(cls) -> Noise:
        """The paper's noise: xi = 1e-6 per step of 0.01, a rate of 1e-4."""
        return cls.from_per_step(NOISE_PER_STEP, NOISE_STEP)

    def as_dict(self) -> dict[str, float | None]:
        return {"noise_rate": self.rate, "noise": self.per_step}
