"""The footnote's variant of Eq. 2 (continuum/saddle_node.py): its roots, its saddle-node,
and stick-slip without noise where Eq. 2 freezes."""

import math

import numpy as np
import pytest

from stickslip.analysis.slips import slip_statistics
from stickslip.continuum.order_parameter import (
    bistability_edge,
    fluid_roots,
    reaction_with_derivatives,
)
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import run_pde
from stickslip.continuum.saddle_node import (
    SOLID_SHIFT,
    run_pde_saddle_node,
    saddle_node,
    shifted_reaction,
    solid_root,
)
from stickslip.core.validation import ParameterError

P = ContinuumParameters()


@pytest.mark.parametrize("delta", [0.26, 0.27, 0.28, 0.2876])
def test_the_fluid_root_is_eq2s_exactly(delta):
    rho_1, _ = fluid_roots(delta, P)
    f, _, _ = shifted_reaction(np.array([rho_1]), np.array([delta]), P, SOLID_SHIFT)
    assert rho_1 < P.rho_star
    assert f[0] == reaction_with_derivatives(np.array([rho_1]), np.array([delta]), P)[0][0]
    assert abs(f[0]) < 1e-15


def test_the_solid_root_sits_below_one_and_meets_the_unstable_root_at_the_saddle_node():
    delta_sn, rho_sn = saddle_node(P)
    assert delta_sn == pytest.approx(0.2876, abs=5e-4)  # near delta = 0.3, as the footnote says
    assert delta_sn < bistability_edge(P)
    for delta in (0.0, 0.2, 0.25, delta_sn - 1e-3):
        rho_s = solid_root(delta, P)
        assert 0.98 < rho_s < 1.0
        # stable: df/drho > 0 at the root (eps rho_t = -f)
        assert shifted_reaction(np.array([rho_s]), np.array([delta]), P, SOLID_SHIFT)[1][0] > 0
    assert math.isnan(solid_root(delta_sn + 1e-3, P))
    # at the saddle-node the root is double: f and df/drho vanish together
    f, f_rho, _ = shifted_reaction(np.array([rho_sn]), np.array([delta_sn]), P, SOLID_SHIFT)
    assert abs(f[0]) < 1e-9 and abs(f_rho[0]) < 1e-3


def test_the_saddle_node_tends_to_eq2s_edge_as_the_shift_vanishes():
    edges = [saddle_node(P, beta)[0] for beta in (1e-3, 1e-4, 1e-5, 1e-6)]
    assert np.all(np.diff(edges) > 0)
    assert bistability_edge(P) - edges[-1] < 1e-3


def test_the_derivative_is_the_reactions(rng):
    rho = rng.uniform(0.0, 1.0, 50)
    delta = rng.uniform(0.0, 0.4, 50)
    f, f_rho, f_delta = shifted_reaction(rho, delta, P, 1e-3)
    h = 1e-7
    assert f_rho == pytest.approx(
        (
            shifted_reaction(rho + h, delta, P, 1e-3)[0]
            - shifted_reaction(rho - h, delta, P, 1e-3)[0]
        )
        / (2 * h),
        rel=1e-5,
        abs=1e-7,
    )
    assert f_delta == pytest.approx(
        (
            shifted_reaction(rho, delta + h, P, 1e-3)[0]
            - shifted_reaction(rho, delta - h, P, 1e-3)[0]
        )
        / (2 * h),
        rel=1e-5,
        abs=1e-7,
    )


def test_it_stick_slips_without_noise_where_eq2_freezes():
    quiet = Noise(rate=0.0)
    variant = run_pde_saddle_node(P, quiet, t_end=500.0)
    standard = run_pde(P, quiet, t_end=500.0)
    stats = slip_statistics(variant, skip=0)
    assert variant.model == "pde-saddle-node" and variant.parameters["solid_shift"] == SOLID_SHIFT
    assert stats["regime"] == "stick-slip" and stats["n_slips"] >= 3
    # it slips past the saddle-node, above it as Eq. 2 slips above its edge (diffusion holds
    # the surface), and below Eq. 2's linear stuck threshold 0.353
    assert saddle_node(P)[0] < stats["onset_stress_ratio_mean"] < 0.3534
    # while stuck it creeps below V_tr (Eq. 6 with rho just below 1)
    stuck = variant.series.extra["phase"] == 0
    assert variant.series.V[stuck].max() <= P.V_tr * (1 + 1e-6)
    assert slip_statistics(standard, skip=0)["regime"] == "stuck"


def test_the_shift_is_checked():
    with pytest.raises(ParameterError, match=r"solid_shift = 0.5 is outside"):
        run_pde_saddle_node(P, Noise(rate=0.0), t_end=1.0, solid_shift=0.5)
