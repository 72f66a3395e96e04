"""The calibration fits recover the continuum's own constants from its own solutions with noise
added, within their standard errors; over seeds the estimates scatter as the errors say; the
extraction from run files; bad input is refused one line per problem; one figure per fit."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stickslip.analysis import calibration as cal
from stickslip.analysis.figures import calibration as figures
from stickslip.continuum.order_parameter import bistability_edge, fluid_roots, reaction
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.continuum.sliding import steady_sliding
from stickslip.core.calibration_file import read_constants, write_calibration
from stickslip.core.runformat import Profiles, Run, Series
from stickslip.core.validation import ParameterError

P = ContinuumParameters()  # the paper's constants: rho_* 0.6, delta_* 0.25, A 25, D 2, ...
SEEDS = range(20)
PULL_RANGE = (0.5, 1.5)  # scatter of the estimates over seeds / their median error


def within(fit, true: dict, k: float = 3.0):
    """|estimate - true| < k standard errors for each constant."""
    for name, value in true.items():
        est, se = fit.values[name], fit.standard_errors[name]
        assert abs(est - value) < k * se, f"{name} = {est:.5g} ± {se:.2g}, true {value}"
        assert 0 < se < 0.2 * abs(value), f"{name}: error {se:.3g} not sensible"


def pull_ratio(estimates: np.ndarray, errors: np.ndarray, true: float) -> float:
    """RMS of (estimate - true)/error over seeds: 1 when the errors are right."""
    return float(np.sqrt(np.mean(((estimates - true) / errors) ** 2)))


def bin_average(y, values, n_bins, width=1.0):
    """Mean of the profile over 1 d_p bins, by 200 midpoint samples per bin (independent of
    the module's own bin_means)."""
    at = -(np.arange(n_bins)[:, None] + (np.arange(200) + 0.5) / 200) * width
    return np.interp(at, y[::-1], values[::-1]).mean(axis=1)


def series(t, sigma, V=None) -> Series:
    zero = np.zeros_like(t)
    return Series(t=t, x=zero, V=zero if V is None else V, sigma=sigma, F=zero, Delta=zero)


# ------------------------------------------------------------------ fluid branch
UP = np.round(np.arange(0.20, 0.4001, 0.01), 3)
SWEEP = np.concatenate([UP, UP[-2::-1]])  # 0.20 .. 0.40 .. 0.20


def sweep_states() -> tuple[np.ndarray, np.ndarray]:
    """Steady rho along the sweep: the solid holds until delta_c, the fluid until delta_*."""
    edge, solid, rho = bistability_edge(P), True, []
    for d in SWEEP:
        solid = d <= edge if solid else d <= P.delta_star
        rho.append(1.0 if solid else fluid_roots(d, P)[0])
    return np.array(rho), np.array(rho) == 1.0


FLUID_NOISE = 0.005


def noisy_sweep(seed):
    rho, solid = sweep_states()
    rng = np.random.default_rng(seed)
    sem = np.full(rho.size, FLUID_NOISE)
    return rho + rng.normal(0.0, FLUID_NOISE, rho.size), sem, solid


def test_fluid_branch_recovers_rho_star_delta_star_A_and_the_edges():
    rho, sem, solid = noisy_sweep(1)
    result = cal.fit_fluid_branch(SWEEP, rho, sem)
    np.testing.assert_array_equal(result.fluid, ~solid)  # the solid branch recognised
    within(result.fit, {"rho_star": 0.6, "delta_star": 0.25, "A": 25.0})
    # the form's upper edge hangs on rho_*, reached only at delta_*: known to some 0.02
    assert abs(result.delta_c - 0.2933) < 3 * result.delta_c_se < 0.1
    assert result.failure_edges == ((0.29, 0.30),)  # the solid failed past delta_c = 0.2933
    assert result.refreeze_edges == ((0.25, 0.26),)  # the fluid froze at delta_* = 0.25
    assert result.fit.reduced_chi2 == pytest.approx(1.0, abs=0.6)
    assert result.fit.residuals.size == (~solid).sum()


def test_fluid_branch_errors_match_the_scatter_over_seeds():
    rows = []
    for seed in SEEDS:
        rho, sem, _ = noisy_sweep(100 + seed)
        result = cal.fit_fluid_branch(SWEEP, rho, sem)
        fit = result.fit
        rows.append(
            [(fit.values[n], fit.standard_errors[n]) for n in fit.names]
            + [(result.delta_c, result.delta_c_se)]
        )
    rows = np.array(rows)
    for i, true in enumerate((0.6, 0.25, 25.0, bistability_edge(P))):
        ratio = pull_ratio(rows[:, i, 0], rows[:, i, 1], true)
        assert PULL_RANGE[0] < ratio < PULL_RANGE[1], (i, ratio)


def test_compare_forms_finds_no_better_form_for_eq2_data_and_one_for_other_data():
    rho, sem, _ = noisy_sweep(2)
    same = cal.compare_forms(SWEEP, rho, sem)
    assert same.clearly_better is None
    assert set(same.fits) == {"eq2", "power_law", "linear"}
    assert "no form fits clearly better" in same.verdict
    assert same.fits["linear"].reduced_chi2 > 3 * same.fits["eq2"].reduced_chi2
    # a branch bending the other way (concave): Eq. 2's form cannot follow it
    delta = np.round(np.arange(0.26, 0.4001, 0.01), 3)
    noise = np.random.default_rng(3).normal(0, 0.005, delta.size)
    concave = cal.power_law_rho(delta, 0.5, 8.0, 0.25, 2.0) + noise
    other = cal.compare_forms(delta, concave, np.full(delta.size, 0.005))
    assert other.clearly_better == "power_law"
    at_truth = float(np.sum((noise / 0.005) ** 2)) / (delta.size - 4)
    assert other.fits["power_law"].reduced_chi2 <= at_truth  # the generating form, fitted
    assert other.fits["eq2"].reduced_chi2 > 3 * at_truth
    assert "power_law fits clearly better" in other.verdict


# ------------------------------------------------------------------ constitutive law
SLIDING = ((20.0, 0.2), (20.0, 0.6), (40.0, 0.4))  # (m, V0)
N_BINS = 20


@pytest.fixture(scope="module")
def sliding_states():
    return [(m, V0, steady_sliding(P.replace(m=m, V0=V0))) for m, V0 in SLIDING]


def sliding_run(m, V0, state, rng, snapshots=60, rho_noise=0.02, v_noise=0.02) -> Run:
    """A controlled-V run of steady sliding: the continuum's profiles in 1 d_p bins with
    independent noise at each snapshot, sigma with noise at each series sample."""
    rho = bin_average(state.y, state.rho, N_BINS)
    v = bin_average(state.y, state.v, N_BINS)
    t = np.arange(snapshots) * 0.4
    ts = np.arange(40 * snapshots) * 0.01
    return Run(
        model="synthetic",
        parameters={"m": m, "V0": V0},
        series=series(ts, state.sigma * (1 + 0.05 * rng.standard_normal(ts.size))),
        profiles=Profiles(
            y=-(np.arange(N_BINS) + 0.5),
            t=t,
            rho=np.clip(rho + rng.normal(0, rho_noise, (t.size, N_BINS)), 0.0, 1.0),
            v=v + rng.normal(0, v_noise * V0, (t.size, N_BINS)),
        ),
    )


def profiles_for(states, seed):
    rng = np.random.default_rng(seed)
    return [
        cal.sliding_profile(sliding_run(m, V0, s, rng), settling_time=0.0, source=f"r{i}.h5")
        for i, (m, V0, s) in enumerate(states)
    ]


def test_constitutive_law_recovers_mu_f_and_q(sliding_states):
    profiles = profiles_for(sliding_states, 4)
    result = cal.fit_constitutive_law(profiles)
    within(result.fit, {"mu_f": 12.0, "q": 2.5})
    assert result.fit.values["q"] == pytest.approx(2.5, abs=0.05)
    # the bins used: below the plate, where the layer flows; not in the creeping depth
    for used in result.used:
        assert 5 <= used.sum() <= 12 and used[1] and not used[0]
        assert not used[-4:].any()
    assert result.fit.residuals.size == sum(u.sum() for u in result.used)


def test_constitutive_law_log_linear_fit_at_bin_means_would_be_biased(sliding_states):
    """Why the fit differences Eq. 3 over the bins: the local law at bin means, on noiseless
    profiles, misses q by some 4 % and mu_f by 5-10 %, more than the errors above."""
    x, z = [], []
    for _, V0, s in sliding_states:
        rho = bin_average(s.y, s.rho, N_BINS)
        v = bin_average(s.y, s.v, N_BINS)
        rate = (v[:-2] - v[2:]) / 2.0
        keep = rate > 1e-3 * V0
        x.append(np.log(1 - rho[1:-1][keep]))
        z.append(np.log(rate[keep] / -s.sigma))
    q, minus_ln_mu = np.polyfit(np.concatenate(x), np.concatenate(z), 1)
    assert abs(q - 2.5) > 0.05 and abs(math.exp(-minus_ln_mu) - 12.0) > 0.4
    exact = cal.fit_constitutive_law(profiles_for(sliding_states, 4)).fit
    assert abs(exact.values["q"] - 2.5) < abs(q - 2.5)


def test_constitutive_law_errors_match_the_scatter_over_seeds(sliding_states):
    rows = []
    for seed in SEEDS:
        fit = cal.fit_constitutive_law(profiles_for(sliding_states, 200 + seed)).fit
        rows.append([(fit.values[n], fit.standard_errors[n]) for n in ("mu_f", "q")])
    rows = np.array(rows)
    for i, true in enumerate((12.0, 2.5)):
        ratio = pull_ratio(rows[:, i, 0], rows[:, i, 1], true)
        assert PULL_RANGE[0] < ratio < PULL_RANGE[1], (i, ratio)


# ------------------------------------------------------------------ diffusion
def noisy_depth_profile(state, seed, noise=0.01):
    rng = np.random.default_rng(seed)
    rho = bin_average(state.y, state.rho, N_BINS)
    return -(np.arange(N_BINS) + 0.5), rho + rng.normal(0, noise, N_BINS), np.full(N_BINS, noise)


def fit_d(state, m, V0, seed):
    y, rho, sem = noisy_depth_profile(state, seed)
    sigma = -state.sigma  # measured to 0.3 %, the MD's block errors
    return cal.fit_diffusion(
        y, rho, sem, sigma, m, 0.6, 0.25, 25.0, sigma_sem=3e-3 * sigma, V0=1.5 * V0, mu_f=10.0
    )


def test_diffusion_recovers_D_and_the_stress(sliding_states):
    m, V0, state = sliding_states[0]
    result = fit_d(state, m, V0, 5)
    within(result.fit, {"D": 2.0})
    assert abs(result.sigma - result.sigma_measured) < 3 * result.sigma_se
    # mu_f = 10 labels the profiles by 12/10 of the speed: V = 0.24 for the run's 0.2
    assert result.fit.values["V"] == pytest.approx(0.24, rel=0.15)
    assert result.rho_bins.shape == (N_BINS,) and result.fit.reduced_chi2 < 2.5


def test_diffusion_errors_match_the_scatter_over_seeds(sliding_states):
    rows = []
    for m, V0, state in sliding_states[1:]:
        for seed in range(8):
            fit = fit_d(state, m, V0, 300 + seed).fit
            rows.append((fit.values["D"], fit.standard_errors["D"]))
    rows = np.array(rows)
    ratio = pull_ratio(rows[:, 0], rows[:, 1], 2.0)
    assert PULL_RANGE[0] < ratio < PULL_RANGE[1], ratio


# ------------------------------------------------------------------ relaxation
RELAX_DT = 0.002  # sampling, well below tau = eps/f_rho = 0.02-0.03


def relaxation(delta_before, delta_after, t):
    """rho(t) of the uniform Eq. 2 after the step, from the old fluid state."""
    start = fluid_roots(delta_before, P)[0]
    sol = solve_ivp(
        lambda _, r: -reaction(r, delta_after, P) / P.eps,
        (0.0, float(t[-1])),
        [start],
        t_eval=t,
        rtol=1e-10,
        atol=1e-12,
    )
    return sol.y[0]


@pytest.mark.parametrize("step", [(0.40, 0.30), (0.30, 0.34)])
def test_relaxation_recovers_eps(step):
    t = np.arange(0.0, 0.3, RELAX_DT)
    clean = relaxation(*step, t)
    rows = []
    for seed in range(10):
        rng = np.random.default_rng(400 + seed)
        sem = np.full(t.size, 0.005)
        result = cal.fit_relaxation(t, clean + rng.normal(0, 0.005, t.size), sem, 0.6)
        if seed == 0:
            within(result.fit, {"eps": 0.02})
            rho_1, rho_2 = fluid_roots(step[1], P)
            assert result.fit.values["rho_end"] == pytest.approx(rho_1, abs=0.003)
            assert result.tau == pytest.approx(0.02 / ((1 - rho_1) * (rho_2 - rho_1)), rel=0.1)
        rows.append((result.fit.values["eps"], result.fit.standard_errors["eps"]))
    rows = np.array(rows)
    ratio = pull_ratio(rows[:, 0], rows[:, 1], 0.02)
    assert PULL_RANGE[0] < ratio < PULL_RANGE[1], ratio


# ------------------------------------------------------------------ extraction from runs
SCHEDULE = [[0.0, 0.36], [0.4, 0.30], [0.8, 0.34]]
P_LOAD = 50.0


@pytest.fixture(scope="module")
def uniform_run():
    """A uniform-delta run: the uniform Eq. 2 through SCHEDULE, 5 bins with noise, the two
    wall bins off by 0.2 (wall layering, to be left out), sigma = -delta p with noise."""
    rng = np.random.default_rng(6)
    t = np.arange(0.0, 1.2, RELAX_DT)
    rho = np.empty_like(t)
    state = fluid_roots(SCHEDULE[0][1], P)[0]
    for k, (start, delta) in enumerate(SCHEDULE):
        end = SCHEDULE[k + 1][0] if k + 1 < len(SCHEDULE) else t[-1] + RELAX_DT
        inside = (t >= start) & (t < end)
        sol = solve_ivp(
            lambda _, r, d=delta: -reaction(r, d, P) / P.eps,
            (start, end),
            [state],
            t_eval=t[inside],
            dense_output=True,
            rtol=1e-10,
            atol=1e-12,
        )
        rho[inside], state = sol.y[0], float(sol.sol(end)[0])
    profile = rho[:, None] + rng.normal(0, 0.005, (t.size, 5))
    profile[:, [0, -1]] += 0.2
    applied = np.array([d for _, d in SCHEDULE])[
        np.searchsorted([s for s, _ in SCHEDULE], t, "right") - 1
    ]
    ts = np.arange(0.0, 1.2, 0.001)
    delta_ts = np.interp(ts, t, applied)
    return Run(
        model="synthetic",
        parameters={"p": P_LOAD, "delta_schedule": SCHEDULE},
        series=series(ts, -P_LOAD * delta_ts * (1 + 0.01 * rng.standard_normal(ts.size))),
        profiles=Profiles(y=-(np.arange(5) + 0.5), t=t, rho=profile, v=np.zeros_like(profile)),
    )


def test_stress_steps_take_the_steady_half_of_each_step(uniform_run):
    steps = cal.stress_steps(uniform_run, source="u.h5")
    np.testing.assert_array_equal(steps.delta, [0.36, 0.30, 0.34])
    np.testing.assert_allclose(steps.t_start, [0.0, 0.4, 0.8])
    true = [fluid_roots(d, P)[0] for d in steps.delta]
    assert np.all(np.abs(steps.rho - true) < 3 * steps.rho_sem)  # walls left out
    # noise 0.005 per bin, 3 inner bins, 100 samples in each last half
    np.testing.assert_allclose(steps.rho_sem, 0.005 / math.sqrt(300), rtol=0.6)
    np.testing.assert_allclose(steps.delta_measured, steps.delta, rtol=3e-3)
    assert steps.source == "u.h5"
    everything = cal.stress_steps(uniform_run, wall_bins=0)
    assert np.all(everything.rho > steps.rho + 0.07)  # the wall bins' 0.2 over 5 bins


def test_relaxation_after_a_step_of_a_run_recovers_eps(uniform_run):
    data = cal.relaxation_after_step(uniform_run, 1)
    assert (data.delta_before, data.delta_after, data.t_step) == (0.36, 0.30, 0.4)
    assert data.t[0] == pytest.approx(0.4) and data.t[-1] < 0.8
    np.testing.assert_allclose(data.rho_sem, 0.005 / math.sqrt(3), rtol=0.3)
    result = cal.fit_relaxation(data.t, data.rho, data.rho_sem, 0.6, t_step=data.t_step)
    within(result.fit, {"eps": 0.02})


def test_sliding_profile_differences_v_over_neighbouring_bins():
    y = -(np.arange(6) + 0.5)
    t = np.arange(20) * 0.5
    v = np.tile(0.1 * (y + 6.0), (t.size, 1))  # dv/dy = 0.1 everywhere
    run = Run(
        model="synthetic",
        parameters={"m": 20.0, "V0": 0.6},
        series=series(np.arange(100) * 0.1, np.full(100, -6.0)),
        profiles=Profiles(y=y, t=t, rho=np.full((t.size, 6), 0.5), v=v),
    )
    prof = cal.sliding_profile(run)
    np.testing.assert_allclose(prof.strain_rate[1:-1], 0.1)
    assert np.isnan(prof.strain_rate[[0, -1]]).all()
    assert (prof.sigma, prof.sigma_sem, prof.m, prof.V0) == (6.0, 0.0, 20.0, 0.6)
    assert prof.bin_width == 1.0


def test_block_mean_error_allows_for_correlation():
    """AR(1) samples of correlation time ~ 20: the block error matches the true error of the
    mean, where the naive one is some 4.5 times too small."""
    phi, n, ratios, naive = 0.9, 4000, [], []
    true_se = math.sqrt((1 + phi) / (1 - phi) / n) / math.sqrt(1 - phi**2)
    for seed in range(30):
        rng = np.random.default_rng(500 + seed)
        e = rng.standard_normal(n)
        x = np.empty(n)
        x[0] = e[0] / math.sqrt(1 - phi**2)
        for i in range(1, n):
            x[i] = phi * x[i - 1] + e[i]
        _, se = cal.block_mean(x)
        ratios.append(se / true_se)
        naive.append(x.std(ddof=1) / math.sqrt(n) / true_se)
    assert 0.8 < np.median(ratios) < 1.2
    assert np.median(naive) < 0.3


# ------------------------------------------------------------------ bad input
def one_line_each(err: pytest.ExceptionInfo, count: int) -> list[str]:
    lines = str(err.value).split("\n")
    assert len(lines) == count == len(err.value.problems), lines
    return lines


def test_fits_refuse_unusable_input():
    with pytest.raises(ParameterError) as err:
        cal.fit_fluid_branch(SWEEP, np.ones(SWEEP.size), np.full(SWEEP.size, 0.01))
    (line,) = one_line_each(err, 1)
    assert "fluid branch" in line and "= 0" in line and "[5, inf)" in line
    with pytest.raises(ParameterError) as err:
        cal.fit_fluid_branch([0.3, 0.31], [0.2, 0.1, 0.1], [0.0, 0.01, 0.01])
    one_line_each(err, 2)  # lengths, and the non-positive error
    with pytest.raises(ParameterError) as err:
        cal.fit_constitutive_law([])
    assert "profiles = 0" in one_line_each(err, 1)[0]
    with pytest.raises(ParameterError) as err:
        cal.fit_relaxation([0, 1, 2], [0.1, 0.1, 0.1], [0.01] * 3, 0.45)
    lines = one_line_each(err, 2)
    assert "samples = 3" in lines[0] and "rho_star = 0.45" in lines[1]
    with pytest.raises(ParameterError) as err:
        cal.fit_diffusion(
            [0, -1, -3, -4],
            [0.5] * 4,
            [0.01] * 4,
            6.0,
            20.0,
            0.6,
            0.25,
            25.0,
            sigma_sem=0.1,
            V0=0.2,
        )
    assert "one height" in one_line_each(err, 1)[0]
    with pytest.raises(ParameterError) as err:
        cal.block_mean(np.ones(5))
    assert "samples in the steady part = 5" in one_line_each(err, 1)[0]


def test_extraction_refuses_runs_without_the_fields(uniform_run):
    bare = Run(model="md", parameters={}, series=uniform_run.series, profiles=None)
    with pytest.raises(ParameterError, match="x.h5: parameter delta_schedule missing"):
        cal.stress_steps(bare, source="x.h5")
    with pytest.raises(ParameterError, match="parameter m missing"):
        cal.sliding_profile(bare)
    falling = Run(
        model="md",
        parameters={"p": 1.0, "delta_schedule": [[1.0, 0.3], [0.5, 0.2]]},
        series=uniform_run.series,
        profiles=uniform_run.profiles,
    )
    with pytest.raises(ParameterError, match="start times must rise"):
        cal.stress_steps(falling)
    with pytest.raises(ParameterError, match="step 0 "):
        cal.stress_steps(uniform_run, settling_time=0.39)  # too few steady samples
    with pytest.raises(ParameterError, match="step = 3"):
        cal.relaxation_after_step(uniform_run, 3)


# ------------------------------------------------------------------ figures and the file
def test_one_figure_per_fit_and_the_calibration_file(tmp_path, sliding_states, uniform_run):
    rho, sem, _ = noisy_sweep(1)
    fluid = cal.fit_fluid_branch(SWEEP, rho, sem)
    profiles = profiles_for(sliding_states, 4)
    law = cal.fit_constitutive_law(profiles)
    m, V0, state = sliding_states[0]
    y, rho_y, sem_y = noisy_depth_profile(state, 5)
    diffusion = cal.fit_diffusion(
        y, rho_y, sem_y, -state.sigma, m, 0.6, 0.25, 25.0, sigma_sem=0.02, V0=V0
    )
    data = cal.relaxation_after_step(uniform_run, 1)
    relax = cal.fit_relaxation(data.t, data.rho, data.rho_sem, 0.6, t_step=data.t_step)
    written = [
        *figures.fluid_branch_figure(SWEEP, rho, sem, fluid, tmp_path / "fluid"),
        *figures.constitutive_figure(profiles, law, tmp_path / "law.png"),
        *figures.diffusion_figure(y, rho_y, sem_y, diffusion, tmp_path / "diffusion"),
        *figures.relaxation_figure(data.t, data.rho, data.rho_sem, relax, tmp_path / "relax"),
    ]
    assert sorted(p.name for p in written) == sorted(
        f"{n}.{s}" for n in ("fluid", "law", "diffusion", "relax") for s in ("png", "pdf")
    )
    assert all(p.stat().st_size > 1000 for p in written)
    constants = [
        *cal.calibrated_constants(fluid.fit, "fluid_branch", ["u.h5"]),
        *cal.calibrated_constants(law.fit, "constitutive_law", [p.source for p in profiles]),
        *cal.calibrated_constants(diffusion.fit, "diffusion", ["r0.h5"], names=["D"]),
        *cal.calibrated_constants(relax.fit, "relaxation", ["u.h5"], names=["eps"]),
    ]
    path = write_calibration(tmp_path / "calibration.toml", constants)
    values = read_constants(path)
    assert set(values) == {"rho_star", "delta_star", "A", "D", "eps", "mu_f", "q"}
    assert values["q"] == law.fit.values["q"]
    ContinuumParameters(**values)  # the calibrated constants make a valid parameter set
