"""Property-based tests of both continuum models over the parameter box users may ask for.

The box: V0 in [1e-5, 1], kappa in [0.5, 50], m in [5, 100], eps in [0.005, 0.5] (all drawn
log-uniformly) and the paper's noise xi in {0} or [1e-10, 1e-2] per step of 0.01 (a rate up
to 1 per unit time). Each example runs from the unloaded spring, or preloaded to 0.3 m/kappa
(below the stuck-state threshold, so that a slip comes within the run even at tiny V0).

Properties (each could fail):

* every series is finite and no floating-point overflow or invalid operation is raised;
* rho stays within [rho_1, 1], rho_1 the fluid root at the largest surface stress ratio
  reached, up to the noise (what one step's noise and the reaction's lag can push below);
* the plate never moves backwards while the spring pulls it forward (V >= 0 where
  Delta >= 0), up to round-off, and the layer only resists motion (sigma V <= 0; a stuck
  plate on a compressed spring, Delta < 0, is held with sigma > 0 and may creep back);
* the analysis classifies the run as the model's own switch record says: "stuck" if it never
  switched to slip, "sliding" if it never switched back, else "stick-slip".

The examples are bounded (``max_examples``) so that the suite runs in the default test run;
``STICKSLIP_EXTREMES_EXAMPLES`` raises the count for a longer search.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from stickslip.analysis.slips import slip_statistics
from stickslip.continuum.order_parameter import fluid_roots
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import run_pde
from stickslip.continuum.plate import SLIP, STICK
from stickslip.continuum.reduced import DEFAULT_XI_C, ReducedFrontModel, run_reduced
from stickslip.core.paper import NOISE_STEP
from stickslip.core.validation import ParameterError

EXAMPLES = int(os.environ.get("STICKSLIP_EXTREMES_EXAMPLES", "0"))


def log_uniform(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(math.log10(low), math.log10(high)).map(lambda e: 10.0**e)


BOX = st.fixed_dictionaries(
    {
        "V0": log_uniform(1e-5, 1.0),
        "kappa": log_uniform(0.5, 50.0),
        "m": log_uniform(5.0, 100.0),
        "eps": log_uniform(0.005, 0.5),
        "xi": st.one_of(st.just(0.0), log_uniform(1e-10, 1e-2)),
        "preload": st.booleans(),
    }
)


def _scene(box: dict) -> tuple[ContinuumParameters, Noise, float, float]:
    """Parameters, noise, preload deflection and a run length that shows a slip or two."""
    p = ContinuumParameters(V0=box["V0"], kappa=box["kappa"], m=box["m"], eps=box["eps"])
    noise = Noise.from_per_step(box["xi"], NOISE_STEP)
    Delta0 = 0.3 * p.m / p.kappa if box["preload"] else 0.0
    # time to load from Delta0 to a surface stress ratio of 0.4, bounded to keep tests short
    t_load = (0.4 * p.m / p.kappa - Delta0) / max(p.V0, 1e-300)
    t_end = float(np.clip(1.5 * t_load, 20.0, 150.0))
    return p, noise, Delta0, t_end


def _check_common(run, p: ContinuumParameters) -> None:
    s = run.series
    for name in ("t", "V", "sigma", "Delta", "F", "x"):
        assert np.all(np.isfinite(getattr(s, name))), name
    round_off = 1e-12 * max(1.0, float(np.max(np.abs(s.V))))
    pulled = s.Delta >= 0
    assert np.all(s.V[pulled] >= -round_off), "the plate moved backwards against the spring"
    power = s.sigma * s.V  # Eqs. 4, 6: sigma I = -mu_f V, so the layer only dissipates
    assert np.all(power <= 1e-12 * max(1.0, float(np.max(np.abs(s.sigma * s.V)))))
    phase = s.extra["phase"].astype(int)
    slipped = np.any(phase == SLIP)
    restuck = np.any((phase[:-1] == SLIP) & (phase[1:] == STICK))
    expected = "stuck" if not slipped else ("stick-slip" if restuck else "sliding")
    assert slip_statistics(run)["regime"] == expected


def _valid_cut_off(p: ContinuumParameters, noise: Noise, xi_c: float) -> bool:
    try:
        ReducedFrontModel(p, noise.rate, xi_c)
    except ParameterError:
        return False
    return True


def _run_quietly(fn, *args, **kwargs):
    with warnings.catch_warnings(), np.errstate(over="raise", invalid="raise"):
        warnings.simplefilter("error", RuntimeWarning)
        return fn(*args, **kwargs)


@settings(
    max_examples=EXAMPLES or 12,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
@given(box=BOX)
def test_pde_over_the_parameter_box(box):
    p, noise, Delta0, t_end = _scene(box)
    initial = None
    dy = 0.2  # the default grid's order of accuracy is tested elsewhere; keep examples short
    if Delta0:
        n = int(round(p.Ly / dy)) + 1
        initial = {"rho": np.ones(n), "Delta": Delta0, "V": 0.0}
    run = _run_quietly(run_pde, p, noise, t_end=t_end, dy=dy, initial=initial, seed=1)
    _check_common(run, p)
    rho = np.concatenate([run.profiles.rho.ravel(), run.series.extra["rho_surface"]])
    assert np.all(np.isfinite(rho))
    assert rho.max() <= 1.0 + 1e-6  # float32 profiles
    delta_max = float(np.max(np.abs(run.series.sigma))) / p.m
    rho_1 = fluid_roots(delta_max, p)[0] if delta_max > p.delta_star else 1.0
    steps = np.diff(run.series.t)
    allowance = noise.rate * (float(steps.max()) + p.eps) + 1e-6
    assert rho.min() >= min(rho_1, 1.0) - allowance


@settings(
    max_examples=EXAMPLES or 40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
@given(box=BOX)
# failures this suite found (each fixed): a cut-off too deep for the front law, so xi
# switched between the two laws without end (now refused, and a valid one chosen)
@example(box={"V0": 1.0, "kappa": 1.0, "m": 10**0.75, "eps": 0.01, "xi": 0.01, "preload": False})
# a preloaded layer that could not hold the spring started in stick above V_tr, where no
# switch is ever crossed (now it starts in slip)
@example(box={"V0": 1.0, "kappa": 1.0, "m": 100.0, "eps": 0.1, "xi": 1e-3, "preload": True})
# explosive growth: one step crossed both V_tr and xi_c, and the step was landed on the
# later switch, or not landed at all (now the earlier one is landed on, or the step retried)
@example(box={"V0": 1.0, "kappa": 10.0, "m": 10.0, "eps": 10**-1.5, "xi": 0.0, "preload": True})
@example(box={"V0": 1.0, "kappa": 10**0.75, "m": 10**0.75, "eps": 0.01, "xi": 0.0, "preload": True})
def test_reduced_model_over_the_parameter_box(box):
    p, noise, Delta0, t_end = _scene(box)
    # the cut-off must separate the regimes (the model refuses it otherwise): the smallest
    # valid one of 1e-2 * 2^k, as a user would raise it after the model's message
    xi_c = next(
        (x for x in DEFAULT_XI_C * 2.0 ** np.arange(12) if _valid_cut_off(p, noise, x)), None
    )
    assume(xi_c is not None)  # noise so strong that no front can form: outside the model
    model = ReducedFrontModel(p, noise.rate, xi_c)
    initial = None
    if Delta0:
        # xi at the unloaded layer's noise floor, as from rest (1e-300 without noise)
        xi0 = max(0.5 * noise.rate / -model.growth_rate(0.0), 1e-300)
        initial = {"Delta": Delta0, "V": 0.0, "xi": min(xi0, 0.5 * xi_c)}
    run = _run_quietly(run_reduced, p, noise, t_end=t_end, xi_c=xi_c, initial=initial)
    _check_common(run, p)
    xi = run.series.extra["xi"]
    assert np.all(np.isfinite(xi)) and np.all(xi >= 0) and np.all(xi <= p.m / 2)


CORNERS = [
    {"V0": V0, "kappa": kappa, "m": m, "eps": eps}
    for V0 in (1e-5, 1.0)
    for kappa in (0.5, 50.0)
    for m in (5.0, 100.0)
    for eps in (0.005, 0.5)
]


@pytest.mark.parametrize("corner", CORNERS, ids=lambda c: "-".join(f"{v:g}" for v in c.values()))
def test_box_corners(corner):
    """The box's 16 corners (paper's noise, preloaded), which random draws rarely reach."""
    p, noise, Delta0, t_end = _scene({**corner, "xi": 1e-6, "preload": True})
    n = int(round(p.Ly / 0.2)) + 1
    initial = {"rho": np.ones(n), "Delta": Delta0, "V": 0.0}
    _check_common(_run_quietly(run_pde, p, noise, t_end=t_end, dy=0.2, initial=initial), p)
    initial = {"Delta": Delta0, "V": 0.0, "xi": 0.5 * noise.rate / p.kappa}
    _check_common(_run_quietly(run_reduced, p, noise, t_end=t_end, initial=initial), p)
