"""The PDE's stored run against the paper's equations, checked from the stored data alone.

Two checks, each independent of the stress the solver used to drive the plate:

* Eq. 4, sigma = -mu_f V [int_{-Ly}^0 (1 - rho)^q dy]^(-1): at every stored profile taken in
  slip (where the paper uses Eq. 4), the stress recomputed from the run's mu_f and q, the
  stored plate velocity V and the stored rho profile (trapezoid rule over the stored depths)
  must match the stored sigma to ``EQ4_RTOL``.
* The plate's work-energy balance, Eq. 1 (m dV/dt = sigma + kappa Delta, dDelta/dt = V0 - V,
  Delta the spring deflection): d/dt [m V^2/2 + kappa Delta^2/2] = kappa V0 Delta + sigma V,
  the power of the pulling point minus the layer's dissipation -sigma V. Integrated from the
  run's start to every stored row over a run with three slips that start and end, its error
  must stay within ``ENERGY_RTOL`` of the energy the layer dissipated over the run.

The run: the paper's plate (m = 20, kappa = 2.7) and constants at V0 = 0.03 with the default
step control, 200 time units, profiles every 0.1.
"""

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from stickslip.analysis.slips import detect_slips
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import run_pde
from stickslip.continuum.plate import SLIP
from stickslip.core.runformat import Run

P = ContinuumParameters(V0=0.03)

EQ4_RTOL = 1e-5
"""Eq. 4's relative misfit allowed. The profiles are stored as float32: rho rounded by up to
2^-24 changes (1 - rho)^q by q 2^-24 (1 - rho)^(q-1), so the integral by at most
q 2^-24 int (1 - rho)^(q-1) dy / int (1 - rho)^q dy relative, 4.2e-6 over this run's slip
profiles (the fluid layer's 1 - rho at the plate stays above 0.046); sigma and V are float64
and Newton's tolerance is 1e-10. Measured: 2.3e-7."""

ENERGY_RTOL = 1e-3
"""The balance error allowed, as a fraction of the energy dissipated over the run. Its
resolution: slip steps up to ``H_SLIP`` (asserted), against the plate's period 2 pi/omega =
17 (omega = sqrt(kappa/m) = 0.37). Over a step, the BDF2 step and the trapezoid rule used here
differ by (2/9 - 1/12) h^3 times the third time derivative, which for a plate oscillating at
omega is a relative (5/36)(h omega)^2 = 4.2e-4 of the energy that flows at h = H_SLIP; the
stick phase, where Eq. 5 drops the plate's inertia, adds at most m V_tr^2/2 = 1e-5 per switch
(4e-7 of the 25 dissipated). Measured: 2.5e-4."""

H_SLIP = 0.15
"""The longest step in slip the energy tolerance was sized for (this run's: 0.128)."""


@pytest.fixture(scope="module")
def run() -> Run:
    """The paper's plate at V0 = 0.03 through three slips, each started and ended."""
    out = run_pde(P, Noise(rate=1e-4), t_end=200.0, profile_interval=0.1)
    slips = detect_slips(out)
    assert len(slips) == 3 and all(s.complete for s in slips)
    return out


def eq4_misfit(run: Run, mu_f: float, q: float) -> float:
    """The largest |sigma_Eq4/sigma - 1| over the stored profiles taken in slip, with
    sigma_Eq4 = -mu_f V / int (1 - rho)^q dy (Eq. 4) from the stored V and rho profile."""
    s, profiles = run.series, run.profiles
    rows = np.searchsorted(s.t, profiles.t)
    assert np.array_equal(s.t[rows], profiles.t), "a profile without its series row"
    slip = s.extra["phase"][rows] == SLIP
    assert np.count_nonzero(slip) >= 100, "too few profiles in slip to test Eq. 4"
    deficit = np.clip(1.0 - profiles.rho[slip].astype(float), 0.0, None)
    fluidity = abs(np.trapezoid(deficit**q, profiles.y, axis=1))  # y runs from 0 down
    sigma_eq4 = -mu_f * s.V[rows][slip] / fluidity
    return float(np.max(np.abs(sigma_eq4 / s.sigma[rows][slip] - 1.0)))


def energy_misfit(run: Run, m: float, kappa: float, stress_factor: float = 1.0) -> float:
    """The largest |[m V^2/2 + kappa Delta^2/2]_0^t - int_0^t (kappa V0 Delta + sigma V) dt'|
    over the stored rows (trapezoid rule), over the energy the layer dissipated,
    -int sigma V dt, over the whole run (Eq. 1). ``stress_factor`` scales the stored sigma."""
    s, V0 = run.series, float(run.parameters["V0"])
    sigma = stress_factor * s.sigma
    energy = 0.5 * m * s.V**2 + 0.5 * kappa * s.Delta**2
    supplied = cumulative_trapezoid(kappa * V0 * s.Delta + sigma * s.V, s.t, initial=0.0)
    dissipated = -np.trapezoid(sigma * s.V, s.t)
    return float(np.max(np.abs(energy - energy[0] - supplied)) / dissipated)


def test_stored_stress_follows_eq4(run):
    p = run.parameters
    assert eq4_misfit(run, p["mu_f"], p["q"]) <= EQ4_RTOL


def test_eq4_check_fails_on_a_wrong_constant(run):
    """A viscosity 5 % off, or an exponent q off by 0.1, is far outside the tolerance."""
    p = run.parameters
    for mu_f in (0.95 * p["mu_f"], 1.05 * p["mu_f"]):
        assert eq4_misfit(run, mu_f, p["q"]) > 1000 * EQ4_RTOL
    assert eq4_misfit(run, p["mu_f"], p["q"] + 0.1) > 1000 * EQ4_RTOL


def test_plate_energy_balances_with_the_spring(run):
    """Kinetic plus elastic energy gains what the pull supplies less what the layer dissipates
    (Eq. 1), at every stored row of a run of three slips."""
    s, p = run.series, run.parameters
    in_slip = s.extra["phase"][1:] == SLIP
    assert np.diff(s.t)[in_slip].max() <= H_SLIP, "the run is coarser than the tolerance's"
    assert energy_misfit(run, p["m"], p["kappa"]) <= ENERGY_RTOL


def test_energy_check_fails_without_a_term_or_with_a_wrong_stress(run):
    """The balance fails by more than twice its tolerance with the dissipated stress 1 % off,
    the plate's inertia left out (m = 0) or the spring's elastic energy and drive left out
    (kappa = 0)."""
    p = run.parameters
    assert energy_misfit(run, p["m"], p["kappa"], stress_factor=1.01) > 2 * ENERGY_RTOL
    assert energy_misfit(run, 0.0, p["kappa"]) > 2 * ENERGY_RTOL
    assert energy_misfit(run, p["m"], 0.0) > 2 * ENERGY_RTOL
