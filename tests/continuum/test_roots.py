"""Eq. 2 written by its roots (continuum/roots.py): the roots sit where they are put, the
stability of each branch changes at the edges, the derivatives are those of the term, and the
PDE with it stick-slips, the slips starting near the yield edge and ending."""

import numpy as np
import pytest

from stickslip.analysis.slips import detect_slips
from stickslip.campaigns import registry
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.roots import roots_reaction, roots_sliding, run_pde_roots
from stickslip.core.validation import ParameterError

TERM = {"fluid_rho0": 0.95, "fluid_slope": 0.1, "freeze_edge": 0.275, "yield_edge": 0.39}
P = ContinuumParameters()


def f(rho, delta, term=TERM):
    rho = np.atleast_1d(np.asarray(rho, dtype=float))
    return roots_reaction(**term).with_derivatives(rho, np.full_like(rho, delta), P)


def test_between_the_edges_the_roots_are_the_fluid_branch_the_unstable_root_and_the_solid():
    delta = 0.33
    r1 = 0.95 - 0.1 * delta
    r1_freeze = 0.95 - 0.1 * 0.275
    r2 = r1_freeze + (1 - r1_freeze) * (delta - 0.275) / (0.39 - 0.275)
    values, slope, _ = f([r1, r2, 1.0], delta)
    assert values == pytest.approx(0.0, abs=1e-14)
    assert slope[0] > 0 and slope[1] < 0 and slope[2] > 0  # fluid and solid stable


def test_below_the_freeze_edge_only_the_solid_and_above_the_yield_edge_only_the_fluid():
    rho = np.linspace(0.0, 0.999, 2000)
    below = f(rho, 0.2)[0]
    assert np.all(below < 0)  # f = (rho - 1)(positive): no root but rho = 1
    assert f(1.0, 0.2)[1][0] > 0
    assert f(1.0, 0.45)[1][0] < 0  # the solid is unstable past the yield edge
    assert f(1.0, 0.389)[1][0] > 0 > f(1.0, 0.391)[1][0]


def test_the_derivatives_are_the_terms():
    rho = np.linspace(0.8, 1.0, 7)
    for delta in (0.2, 0.275, 0.3, 0.39, 0.5):
        h = 1e-7
        value, d_rho, d_delta = f(rho, delta)
        assert d_rho == pytest.approx(
            (f(rho + h, delta)[0] - f(rho - h, delta)[0]) / (2 * h), abs=1e-6
        )
        assert d_delta == pytest.approx(
            (f(rho, delta + h)[0] - f(rho, delta - h)[0]) / (2 * h), abs=1e-6
        )


def test_edges_in_the_wrong_order_are_refused_in_one_line_each():
    with pytest.raises(ParameterError) as err:
        roots_reaction(0.95, 0.1, 0.4, 0.3)
    assert "yield_edge = 0.3 is outside the valid range" in str(err.value)


def test_the_pde_with_the_roots_stick_slips_past_the_yield_edge_and_slips_end():
    """Constants near the MD's (a viscous fluid branch, thin fronts): the layer fails once the
    unstable top layer is deep enough for diffusion (above the yield edge), and freezes again
    before the surface stress falls to the freeze edge."""
    p = ContinuumParameters(V0=0.03, eps=3e-4, D=0.1, mu_f=5e-4, q=5.0)
    run = run_pde_roots(p, Noise(1e-4), t_end=500.0, **TERM)
    events = detect_slips(run)
    assert run.model == "pde-roots" and run.parameters["yield_edge"] == 0.39
    assert len(events) >= 5 and all(e.complete for e in events[:-1])  # they end, re-stick
    onsets = np.array([e.onset_stress_ratio for e in events])
    assert np.all((onsets > TERM["yield_edge"]) & (onsets < 0.55)), onsets
    after = np.array([e.deflection_min for e in events[:-1]]) * p.kappa / p.m
    assert np.all((after > TERM["freeze_edge"]) & (after < onsets[:-1])), after


def test_the_variant_is_registered_with_its_steady_sliding():
    """Its steady sliding flows at a surface stress above the freeze edge, the surface on the
    fluid branch."""
    model = registry.get("pde-roots")
    settings = model.settings()
    assert {k: settings[k] for k in TERM} == TERM
    p = ContinuumParameters(V0=0.3, eps=3e-4, D=0.1, mu_f=5e-4, q=5.0)
    state = model.steady_state(p, Noise(1e-4), settings)
    direct = roots_sliding(p, settings["dy"], **TERM)
    assert state["Delta"] == pytest.approx(-direct.sigma / p.kappa)
    assert direct.stress_ratio > TERM["freeze_edge"]
    fluid = TERM["fluid_rho0"] - TERM["fluid_slope"] * direct.stress_ratio
    assert direct.rho[0] == pytest.approx(fluid, abs=0.02)
