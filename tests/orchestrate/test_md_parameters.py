"""MD parameters: validation, the collision time, the derived step counts, the packing key."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stickslip.core.validation import ParameterError
from stickslip.orchestrate.parameters import MDParameters, collision_time


def test_defaults_are_the_papers_and_silberts():
    p = MDParameters()
    assert (p.m, p.kappa, p.Lx, p.grains) == (20.0, 2.7, 100.0, 3000)
    assert (p.kn, p.gamma_n, p.mu) == (2e5, 50.0, 0.5)
    assert p.kt == pytest.approx(2 / 7 * 2e5)
    assert (p.d_lo, p.d_hi) == (pytest.approx(0.8), pytest.approx(1.2))
    assert p.M == pytest.approx(2000.0) and p.K == pytest.approx(270.0)


def test_collision_time_is_the_duration_of_a_damped_hookean_collision():
    """Integrate a head-on collision of the lightest pair and time the contact."""
    kn, gamma_n, m_eff, v_in = 2e5, 50.0, 0.32, 1.0

    def rhs(_, state):
        delta, rate = state
        return [rate, -kn / m_eff * delta - gamma_n * rate]

    def leaves(_, state):
        return state[0]

    leaves.terminal, leaves.direction = True, -1
    sol = solve_ivp(
        rhs,
        (0, 1),
        [0.0, v_in],
        events=leaves,
        rtol=1e-10,
        atol=1e-14,
        first_step=1e-7,
        max_step=1e-5,
    )
    assert sol.t_events[0][0] == pytest.approx(collision_time(kn, gamma_n, m_eff), rel=1e-6)


def test_time_step_defaults_to_a_fiftieth_of_the_lightest_pairs_collision_time():
    p = MDParameters()
    assert p.m_eff_min == pytest.approx(0.32)
    assert p.time_step == pytest.approx(p.collision_time / 50)
    assert 7e-5 < p.time_step < 9e-5


def test_dt_above_the_energy_bound_of_the_collision_time_is_refused():
    """The bound t_c/25 is the measured one (studies/md_energy_drift.py, docs/md.md)."""
    t_c = MDParameters().collision_time
    assert MDParameters(dt=t_c / 25).time_step == t_c / 25
    with pytest.raises(ParameterError) as err:
        MDParameters(dt=1.01 * t_c / 25)
    (line,) = err.value.problems
    assert line.startswith("dt = ") and "t_c/25" in line and f"{t_c / 25:.4g}]" in line
    assert "energy bound" in line
    with pytest.raises(ParameterError, match=r"dt_factor = 20 is outside the valid range \[25,"):
        MDParameters(dt_factor=20)


def test_every_bad_parameter_is_named_with_value_and_range():
    with pytest.raises(ParameterError) as err:
        MDParameters(grains=5, V0=-0.1, mu=float("nan"), seed=0)
    text = "\n".join(err.value.problems)
    for piece in ("grains = 5", "V0 = -0.1", "mu = nan", "seed = 0", "valid range"):
        assert piece in text
    assert len(err.value.problems) == 4


def test_non_integer_grains_and_overdamped_contacts_are_refused():
    with pytest.raises(ParameterError, match="grains = 2.5 is not an integer"):
        MDParameters(grains=2.5)
    critical = 2 * math.sqrt(2e5 / 0.32)
    with pytest.raises(ParameterError, match="overdamps"):
        MDParameters(gamma_n=critical * 1.01)


def test_intervals_nest_in_whole_steps():
    p = MDParameters(t_end=3.0)
    assert p.n_sample % p.n_series == 0
    assert p.n_steps % p.n_series == 0
    assert p.n_steps * p.time_step >= 3.0 > (p.n_steps - p.n_series) * p.time_step
    assert p.samples_per_profile * p.n_sample * p.time_step == pytest.approx(0.4, rel=0.05)
    with pytest.raises(ParameterError, match="series_interval"):
        MDParameters(series_interval=0.5, sample_interval=0.1)


def test_preload_sets_the_initial_spring_force_to_a_fraction_of_the_plate_weight():
    p = MDParameters(preload=0.25)
    assert p.kappa * p.Delta0 == pytest.approx(0.25 * p.m)


def test_packing_key_ignores_the_drive_but_not_the_packing():
    base = MDParameters()
    assert base.packing_hash() == MDParameters(V0=0.2, kappa=10.0, t_end=5).packing_hash()
    for change in ({"grains": 2999}, {"m": 21.0}, {"mu": 0.4}, {"seed": 2}):
        assert MDParameters(**change).packing_hash() != base.packing_hash()


def test_run_parameters_hold_what_the_analysis_reads():
    run = MDParameters(V0=0.02).run_parameters()
    for key in ("m", "kappa", "V0", "V_tr", "dt", "collision_time", "K", "M"):
        assert np.isfinite(run[key])
