"""The PDE solver of Eqs. 1–6: physics, switching, convergence and extremes."""

import math

import numpy as np
import pytest

from stickslip.analysis.slips import detect_slips, slip_statistics
from stickslip.continuum.analytic import slip_duration
from stickslip.continuum.order_parameter import fluid_roots
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import run_pde
from stickslip.continuum.stepping import StepControl
from stickslip.continuum.stuck_state import stuck_threshold

P = ContinuumParameters()
NOISE = Noise(rate=1e-4)  # the paper's xi = 1e-6 per step of 0.01


@pytest.fixture(scope="module")
def default_run():
    """V0 = 0.01, to just past the second slip."""
    return run_pde(P, NOISE, t_end=390.0)


def test_stick_slip_at_small_V0(default_run):
    slips = detect_slips(default_run)
    assert len(slips) == 2 and all(s.complete for s in slips)
    # the plate never moves backwards, and the layer always resists (sign of Eq. 5)
    s = default_run.series
    assert s.V.min() >= -1e-12
    assert s.sigma.max() <= 1e-12
    # in stick the stress is the spring force (Eq. 5), and Delta = V0 t - x
    stick = s.extra["phase"] == 0
    np.testing.assert_allclose(-s.sigma[stick], s.F[stick], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(s.Delta, P.V0 * s.t - s.x, atol=1e-12)


def test_switch_does_not_chatter(default_run):
    """Each slip is one stick->slip and one slip->stick switch, and lasts several time units."""
    phase = default_run.series.extra["phase"].astype(int)
    switches = np.count_nonzero(np.diff(phase))
    slips = detect_slips(default_run)
    assert switches == 2 * len(slips)
    assert min(s.duration for s in slips) > 5.0


def test_onset_lies_above_the_stuck_state_threshold_and_falls_with_noise():
    """The stuck state is linearly stable below delta_0 = 0.3534 (continuum.stuck_state); a
    weak noise's precursor must grow before the slip, so onsets lie above that, closer for
    stronger noise (xi = 1e-10 .. 1e-6 per step of 0.01)."""
    threshold = stuck_threshold(P)
    onsets = []
    for rate in (1e-8, 1e-6, 1e-4):
        run = run_pde(P, Noise(rate=rate), t_end=320.0)
        onsets.append(detect_slips(run)[0].onset_stress_ratio)
    assert all(o > threshold for o in onsets)
    assert onsets[0] > onsets[1] > onsets[2]


def test_strong_noise_triggers_below_the_linear_threshold():
    """Near the threshold the surface is past the bistable edge and held only by diffusion:
    a perturbation of finite size slips it early. At xi = 1e-3 per step of 0.01 the noise
    is that large."""
    run = run_pde(P, Noise(rate=1e-1), t_end=320.0)
    assert detect_slips(run)[0].onset_stress_ratio < stuck_threshold(P) - 0.01


def test_slip_duration_matches_corrected_eq10(default_run):
    """Eq. 10 (as derived) with the measured onset stress and mean slip stress, within 15 %."""
    slip = detect_slips(default_run)[1]
    predicted = slip_duration(slip.onset_stress_ratio * P.m, slip.slip_stress_ratio * P.m, P)
    assert slip.duration == pytest.approx(predicted, rel=0.15)


def test_stick_phase_is_the_massless_limit_of_eq1():
    """With V_tr 100 times smaller the plate follows Eq. 1 nearly all the time; the slip seen at
    V = 1e-3 must be the same (this fails with the printed sign of Eq. 5)."""
    reference = detect_slips(run_pde(P, NOISE, t_end=300.0), v_on=1e-3)[0]
    inertial = detect_slips(run_pde(P.replace(V_tr=1e-5), NOISE, t_end=300.0), v_on=1e-3)[0]
    assert inertial.onset == pytest.approx(reference.onset, rel=1e-3)
    assert inertial.duration == pytest.approx(reference.duration, rel=2e-3)
    assert inertial.deflection_min == pytest.approx(reference.deflection_min, rel=2e-3)
    assert inertial.v_max == pytest.approx(reference.v_max, rel=2e-3)


def test_same_seed_same_run_other_seed_other_noise():
    a = run_pde(P, NOISE, t_end=60.0, seed=3)
    b = run_pde(P, NOISE, t_end=60.0, seed=3)
    c = run_pde(P, NOISE, t_end=60.0, seed=4)
    np.testing.assert_array_equal(a.series.V, b.series.V)
    np.testing.assert_array_equal(a.profiles.rho, b.profiles.rho)
    assert not np.array_equal(a.profiles.rho[-1], c.profiles.rho[-1])


def test_no_noise_freezes_the_stuck_state():
    """xi = 0: rho = 1 is a fixed point of Eq. 2 even past the threshold, so the spring loads
    for ever (the paper's "freeze"), with no spurious slip."""
    run = run_pde(P, Noise(rate=0.0), t_end=400.0)  # past the first slip with noise (t ~ 270)
    s = run.series
    assert np.all(run.profiles.rho == 1.0)
    assert np.all(s.V == 0.0)
    np.testing.assert_allclose(s.Delta, P.V0 * s.t, rtol=1e-12)
    assert -s.sigma[-1] / P.m > 0.5  # far past the stuck-state threshold


def _slips_at(dt: float, dy: float, t_end: float = 112.0):
    """(period, first onset stress ratio, first onset time) at kappa = 10 (loads fast)."""
    run = run_pde(P.replace(kappa=10.0), NOISE, t_end=t_end, dy=dy, control=StepControl(dt=dt))
    slips = detect_slips(run)
    period = slips[1].onset - slips[0].onset if len(slips) > 1 else math.nan
    return np.array([period, slips[0].onset_stress_ratio, slips[0].onset])


def test_second_order_in_dt_at_fixed_noise_rate():
    """Period and onset stress with fixed steps, against dt = 0.0125 (noise rate fixed)."""
    reference = _slips_at(0.0125, 0.2)
    errors = np.abs([_slips_at(dt, 0.2) - reference for dt in (0.2, 0.1, 0.05)])
    assert np.all(errors[:-1] > errors[1:])
    order = np.log2(errors[1] / errors[2])
    assert np.all((order[:2] > 1.7) & (order[:2] < 2.6)), order


def test_second_order_in_dy_at_fixed_noise_rate():
    """Onset stress and time against dy = 0.125; finer pairs drown in the noise's scatter."""
    reference = _slips_at(0.025, 0.125, t_end=80.0)
    coarse, fine = (np.abs(_slips_at(0.025, dy, t_end=80.0) - reference) for dy in (1.0, 0.5))
    order = np.log2(coarse[1:] / fine[1:])
    assert np.all((order > 1.6) & (order < 2.5)), order


@pytest.mark.parametrize(
    "changes, noise_rate, t_end",
    [
        ({"V0": 1e-4, "kappa": 20.0}, 1e-4, 3800.0),
        ({"V0": 1.0}, 1e-4, 200.0),
        ({"kappa": 20.0}, 1e-4, 120.0),
        ({"eps": 0.1}, 1e-4, 320.0),
        ({}, 1e-1, 300.0),  # xi = 1e-3 per step of 0.01
        ({"eps": 0.005, "kappa": 20.0}, 1e-4, 120.0),
    ],
)
def test_extremes_stay_finite_and_physical(changes, noise_rate, t_end):
    p = P.replace(**changes)
    run = run_pde(p, Noise(rate=noise_rate), t_end=t_end, control=StepControl(h_max=1.0))
    s = run.series
    assert all(np.all(np.isfinite(a)) for a in (s.t, s.V, s.sigma, s.Delta, run.profiles.rho))
    assert s.V.min() >= -1e-12
    delta_max = float(np.max(-s.sigma)) / p.m
    rho_floor = fluid_roots(delta_max, p)[0]
    rho_floor = 0.0 if math.isnan(rho_floor) else rho_floor
    rho = run.profiles.rho
    assert rho.max() <= 1.0 + 1e-6
    assert rho.min() >= rho_floor - 1e-3 - 10 * p.eps * noise_rate
    assert detect_slips(run), "every extreme case reaches a slip within its t_end"


def test_period_falls_logarithmically_with_noise_at_fast_pulling():
    """Fig. 1 inset a (V0 = 0.2): equal drops of the period per decade of xi."""
    p = P.replace(V0=0.2, kappa=10.0)
    periods = []
    for xi in (1e-8, 1e-6, 1e-4):
        run = run_pde(p, Noise.from_per_step(xi, 0.01), t_end=120.0)
        periods.append(slip_statistics(run)["period_mean"])
    drops = -np.diff(periods)
    assert np.all(drops > 0.3)  # per two decades; the period is ~10
    assert drops[0] == pytest.approx(drops[1], rel=0.2)
