"""The reduced front model, Eqs. 1 and 9: convergence, the cut-off, extremes."""

import math

import numpy as np
import pytest

from stickslip.analysis.slips import detect_slips
from stickslip.continuum.analytic import slip_duration
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.reduced import ReducedFrontModel, run_reduced
from stickslip.continuum.reduced_steps import _bdf_weights, _extrapolation_weights
from stickslip.continuum.stepping import StepControl
from stickslip.core.validation import ParameterError

P = ContinuumParameters()
NOISE = Noise(rate=1e-4)


def _observables(run):
    """(period, onset stress ratio, slip duration, peak V, Delta at re-stick) of slip 2."""
    first, second, third = detect_slips(run)[:3]
    return np.array(
        [
            third.onset - second.onset,
            second.onset_stress_ratio,
            second.duration,
            second.v_max,
            second.deflection_min,
        ]
    )


def test_stick_slip_run_in_the_common_format():
    run = run_reduced(P, NOISE, t_end=330.0)
    s = run.series
    assert run.model == "reduced" and run.profiles is None
    assert set(s.extra) == {"phase", "xi"}
    assert np.all(s.extra["xi"] > 0) and s.V.min() >= -1e-12 and s.sigma.max() <= 1e-12
    np.testing.assert_allclose(s.Delta, P.V0 * s.t - s.x, atol=1e-12)
    assert run.attrs["C0"] == pytest.approx(12.656, abs=1e-3)
    # Eq. 10 is this model's slip at constant stress: its duration within 15 %
    slip = detect_slips(run)[1]
    predicted = slip_duration(slip.onset_stress_ratio * P.m, slip.slip_stress_ratio * P.m, P)
    assert slip.duration == pytest.approx(predicted, rel=0.15)


@pytest.mark.parametrize("order", [2, 3])
def test_order_in_dt(order):
    """The reduced model is deterministic: clean convergence at the BDF order with fixed
    steps (the extrapolated backward-Euler start after each switch is O(dt^3) locally, so
    it does not lower order 3). The peak velocity is left out: it is the largest recorded
    point, whose sampling error (O(dt^2)) mixes with the integration error."""

    def observables(dt):
        run = run_reduced(P, NOISE, t_end=330.0, control=StepControl(dt=dt), order=order)
        return np.delete(_observables(run), 3)

    reference = observables(0.005)
    errors = [np.abs(observables(dt) - reference) for dt in (0.08, 0.04)]
    measured = np.log2(errors[0] / errors[1])
    # order 3 is still approached here (2.5-3.0 at dt 0.08 -> 0.04, 2.5-3.0 at 0.04 ->
    # 0.02): the band separates it from order 2 (1.9-2.1)
    low, high = (1.7, 2.5) if order == 2 else (2.4, 3.5)
    assert np.all((measured > low) & (measured < high)), measured


def test_adaptive_steps_meet_their_tolerance():
    reference = _observables(run_reduced(P, NOISE, t_end=330.0, control=StepControl(dt=0.005)))
    adaptive = _observables(run_reduced(P, NOISE, t_end=330.0))  # rtol 1e-4
    np.testing.assert_allclose(adaptive, reference, rtol=1e-2)


def test_cut_off_enters_logarithmically():
    """The paper says the solution does not depend on xi_c as xi_c -> 0. It does, as log xi_c:
    the linear regime must grow xi from its noise floor to xi_c, like a change of noise."""
    weak = Noise(rate=1e-8)
    periods = [
        _observables(run_reduced(P, weak, t_end=400.0, xi_c=xi_c))[0] for xi_c in (1e-4, 1e-3, 1e-2)
    ]
    steps = np.diff(periods)
    assert np.all(steps > 0.5)  # not converging as xi_c shrinks
    assert steps[0] == pytest.approx(steps[1], rel=0.3)


def test_cut_off_below_the_noise_floor_is_refused():
    with pytest.raises(ParameterError, match="xi_c"):
        run_reduced(P, Noise(rate=1e-2), t_end=10.0, xi_c=1e-4)


def test_no_noise_no_slip():
    run = run_reduced(P, Noise(rate=0.0), t_end=400.0)
    assert detect_slips(run) == []
    assert run.series.V.max() < 1e-100


def test_slow_pulling_creeps():
    """Below V_tr the model can carry the pull by creep: in stick V = kappa Delta
    (1 - rho_1)^q xi/mu_f with xi at its noise floor, which grows as lambda -> 0; at
    V0 = 1e-4 it reaches V = V0 before the layer goes unstable, and the plate creeps on."""
    p = P.replace(V0=1e-4, kappa=20.0)
    run = run_reduced(p, NOISE, t_end=4000.0)
    s = run.series
    assert detect_slips(run) == []
    late = s.t > 3000.0
    np.testing.assert_allclose(s.V[late], p.V0, rtol=0.05)
    mean = np.trapezoid(s.V[late], s.t[late]) / (s.t[late][-1] - s.t[late][0])
    assert mean == pytest.approx(p.V0, rel=0.01)


@pytest.mark.parametrize(
    "changes, noise_rate, t_end",
    [
        ({"V0": 1e-3}, 1e-4, 3000.0),
        ({"V0": 1.0}, 1e-4, 300.0),
        ({"kappa": 50.0}, 1e-4, 100.0),
        ({"eps": 0.1}, 1e-4, 400.0),
        ({"eps": 0.005}, 1e-4, 300.0),
        ({"m": 5.0}, 1e-4, 300.0),
        ({"m": 100.0}, 1e-4, 1200.0),
        ({}, 1e-1, 300.0),
    ],
)
def test_extremes_stay_finite(changes, noise_rate, t_end):
    p = P.replace(**changes)
    xi_c = 0.1 if noise_rate > 1e-2 else 1e-2
    run = run_reduced(p, Noise(rate=noise_rate), t_end=t_end, xi_c=xi_c)
    s = run.series
    assert all(np.all(np.isfinite(a)) for a in (s.t, s.V, s.sigma, s.Delta, s.extra["xi"]))
    assert s.V.min() >= -1e-12
    assert detect_slips(run)
    assert math.isclose(s.t[-1], t_end)


def test_cut_off_too_deep_for_the_front_is_refused():
    """Eq. 9's taper (1 - 2 xi/m): a front at xi_c = 0.7 in a layer under m = 5.6 shrinks at
    stresses where the linear regime already grows, so xi would switch laws without end."""
    p = P.replace(V0=1.0, kappa=1.0, m=10**0.75, eps=0.01)
    with pytest.raises(ParameterError, match=r"xi_c = 0.703: a front this deep .* xi_c < 0.55"):
        run_reduced(p, Noise(rate=1.0), t_end=10.0, xi_c=0.703)


def test_a_layer_that_cannot_hold_the_spring_starts_slipping():
    """Given V = 0 but a fluidised layer (xi = 0.5) under a loaded spring, Eq. 6 gives
    V >= V_tr: the run starts in slip, at that V, not in a stick phase above V_tr."""
    run = run_reduced(P, NOISE, t_end=5.0, initial={"Delta": 2.0, "V": 0.0, "xi": 0.5})
    s = run.series
    assert s.extra["phase"][0] == 1
    held = P.kappa * 2.0 * ReducedFrontModel(P, NOISE.rate).fluidity * 0.5 / P.mu_f
    assert s.V[0] == pytest.approx(held, rel=1e-12) and held > P.V_tr


def test_order_other_than_2_or_3_is_refused():
    with pytest.raises(ParameterError, match="order = 4 is not one of 2, 3"):
        run_reduced(P, NOISE, t_end=10.0, order=4)


@pytest.mark.parametrize("nodes", [(0.0, 0.3), (0.0, 0.3, 0.5), (-0.2, 0.0, 0.3, 0.5)])
def test_step_weights_are_exact_for_polynomials(nodes):
    """The BDF weights differentiate, and the predictor weights extrapolate, every
    polynomial of their degree exactly, on uneven points."""
    T = nodes[-1] + 0.4
    for degree in range(len(nodes)):
        y = np.polynomial.Polynomial(np.arange(1.0, degree + 2.0))
        weights = _extrapolation_weights(list(nodes), T)
        assert sum(w * y(t) for w, t in zip(weights, nodes, strict=True)) == pytest.approx(y(T))
    bdf_nodes = list(nodes[-3:]) if len(nodes) > 2 else list(nodes)
    for degree in range(len(bdf_nodes) + 1):
        y = np.polynomial.Polynomial(np.arange(1.0, degree + 2.0))
        bh, cs = _bdf_weights(bdf_nodes, T)
        history = sum(c * y(t) for c, t in zip(cs, bdf_nodes, strict=True))
        assert y(T) - history == pytest.approx(bh * y.deriv()(T))
