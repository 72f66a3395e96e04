"""Property-based tests of both continuum models over the parameter box users may ask for,
each example run through a slip and the loading after it.

The box: V0 in [1e-5, 1], kappa in [0.5, 50], m in [5, 100], eps in [0.005, 0.5] and the noise
rate in [1e-10, 1e-2] per unit time (all drawn log-uniformly); without noise in tests of its
own. A slip from the unloaded spring would take up to ~1e6 time units of loading at the box's
smallest V0, so each example starts preloaded near onset: the spring at the surface stress
ratio where the stuck layer's least stable mode grows at ``GROWTH`` = 1/2 of the largest rate
any stress gives, (2 rho_* - 1)/eps (:func:`stickslip.continuum.stuck_state.stuck_growth_rate`
for the PDE, lambda(sigma) of Eq. 9's linear regime for the reduced model). It runs for the
time the noise needs to grow into a fluid layer at that rate, plus three half periods pi/omega
of the plate (Eq. 10 bounds a slip at constant stress by one), plus 100 eps for the layer to
refreeze and the spring to reload.

Properties, checked on every accepted step (each could fail):

* every series is finite and no floating-point overflow or invalid operation is raised;
* rho (PDE) stays within [rho_1 - tol, 1], rho_1 the fluid root at the largest surface stress
  ratio reached and tol one step's noise, the noise rate times the longest step;
* a stuck plate moves the way the spring pulls it (V Delta >= 0, Eq. 6; in slip the plate's
  inertia may carry it on), and the layer only resists motion (sigma V <= 0);
* the plate's energy balance holds in every slip (:func:`energy_balance`): spring work =
  dissipation + change of kinetic energy, within a tolerance derived from the integrator's
  rtol (:func:`energy_tolerance`); the balance with the spring's elastic energy and Eq. 4
  recomputed from the stored profiles, at pinned tolerances, is test_energy_balance.py's;
* the switch record agrees with V (:func:`check_switch_record`): a step taken in stick ends
  with |V| < V_tr, one in slip with |V| or the velocity the layer would hold the plate at no
  smaller, except the step that ends on a switch, which ends just past it (within the
  landing tolerance);
* the step count is bounded (:func:`check_step_count`): no more rejected steps than accepted
  ones, and attempts per unit time below what resolving the model's time scales takes;
* the analysis names the run as the switch record says ("stuck", "stick-slip", or one of the
  sliding regimes), with the events the record's slips give once joined by the chatter rule
  (:mod:`stickslip.analysis.slips`).

The box searches print the fraction of their examples that slipped (and re-stuck) and fail
below ``MIN_SLIPPED``. The default run draws 36 PDE and 40 reduced examples; the searches
marked slow draw 400 and 1000; ``STICKSLIP_EXTREMES_EXAMPLES`` sets the number of examples of
every search here (``STICKSLIP_EXTREMES_EXAMPLES=200 python -m pytest
tests/continuum/test_extremes.py``).
"""

from __future__ import annotations

import math
import os
import warnings
from itertools import pairwise

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from stickslip.analysis.detection import merge_close, time_below
from stickslip.analysis.slips import default_merge_gap, slip_statistics
from stickslip.continuum.order_parameter import fluid_roots
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import DEFAULT_CONTROL as PDE_CONTROL
from stickslip.continuum.pde import run_pde
from stickslip.continuum.plate import SLIP, STICK
from stickslip.continuum.reduced import DEFAULT_CONTROL as REDUCED_CONTROL
from stickslip.continuum.reduced import DEFAULT_XI_C, ReducedFrontModel, run_reduced
from stickslip.continuum.stepping import LANDED
from stickslip.continuum.stuck_state import stuck_growth_rate, stuck_threshold
from stickslip.core.paper import NOISE_STEP
from stickslip.core.validation import ParameterError

EXAMPLES = int(os.environ.get("STICKSLIP_EXTREMES_EXAMPLES", "0"))
SEARCH = {"deadline": None, "derandomize": True}  # every search: reproducible, untimed
DY = 0.2  # the default grid's order of accuracy is tested elsewhere; keep examples short
GROWTH = 0.5  # the preload's growth rate, as a fraction of the largest, (2 rho_* - 1)/eps
U_ONSET = 0.1  # the solid deficit 1 - rho at the plate by which a slip has started
MIN_SLIPPED = 0.9  # the fraction of PDE examples that must slip (else the scene is wrong)
MIN_RESTUCK = 0.2
"""The fraction of the examples that slipped whose slip must end, the plate stuck and loaded
again (the box holds pulling speeds at which the plate slides on: 29 of 38 PDE and 13 of 42
reduced examples re-stuck with the default seeds); a model whose slips stopped ending would
fall to 0."""
# 1/beta, beta the implicit coefficient of a step (y - H = beta h f(y)), at the largest step
# ratio the controllers allow: variable-step BDF2 at ratio 2 has beta = 3/5; BDF3 at ratio 1.8
# (constant steps before) has beta = 0.472
INV_BETA = {"pde": 5.0 / 3.0, "reduced": 2.15}


def log_uniform(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(math.log10(low), math.log10(high)).map(lambda e: 10.0**e)


PLATES = {
    "V0": log_uniform(1e-5, 1.0),
    "kappa": log_uniform(0.5, 50.0),
    "m": log_uniform(5.0, 100.0),
    "eps": log_uniform(0.005, 0.5),
}
BOX = st.fixed_dictionaries({**PLATES, "noise_rate": log_uniform(1e-10, 1e-2)})
QUIET_BOX = st.fixed_dictionaries(PLATES)  # without noise


def _params(box: dict) -> ContinuumParameters:
    return ContinuumParameters(V0=box["V0"], kappa=box["kappa"], m=box["m"], eps=box["eps"])


def _preload_growth(p: ContinuumParameters) -> float:
    return GROWTH * (2.0 * p.rho_star - 1.0) / p.eps


def _run_length(p: ContinuumParameters, growth: float, seed_deficit: float) -> float:
    """Growth from ``seed_deficit`` to U_ONSET at rate ``growth``, three half periods of the
    plate, and 100 eps."""
    onset = math.log(U_ONSET / seed_deficit) / growth
    return onset + 3.0 * math.pi / p.omega + 100.0 * p.eps


def _pde_preload(p: ContinuumParameters) -> float:
    """The deflection at which the stuck layer's least stable mode grows at the preload rate."""
    rate = _preload_growth(p)
    low = stuck_threshold(p, DY)
    high = low + 0.1
    while stuck_growth_rate(high, p, DY) < rate:
        high += 0.1
    delta = brentq(lambda d: stuck_growth_rate(d, p, DY) - rate, low, high, xtol=1e-8)
    return delta * p.m / p.kappa


def _noise_seed(noise_rate: float, growth: float) -> float:
    """The deficit the noise seeds a mode growing at ``growth`` with: (rate/2)/growth."""
    return 0.5 * noise_rate / growth


def _run_quietly(fn, *args, **kwargs):
    with warnings.catch_warnings(), np.errstate(over="raise", invalid="raise"):
        warnings.simplefilter("error", RuntimeWarning)
        return fn(*args, **kwargs)


def run_pde_example(p: ContinuumParameters, noise: Noise, deficit: float = 0.0, seed: int = 1):
    """The PDE preloaded near onset, from rho = 1 - ``deficit``, through a slip."""
    growth = _preload_growth(p)
    t_end = _run_length(p, growth, deficit or _noise_seed(noise.rate, growth))
    n = int(round(p.Ly / DY)) + 1
    initial = {"rho": np.full(n, 1.0 - deficit), "Delta": _pde_preload(p), "V": 0.0}
    return _run_quietly(run_pde, p, noise, t_end=t_end, dy=DY, initial=initial, seed=seed)


# --- the checks ----------------------------------------------------------------------------


def slip_windows(phase: np.ndarray) -> list[tuple[int, int]]:
    """Rows (first, last) of each slip: from the row its first step starts at (the landed
    switch, or the run's start) to the end of its last step. A row's phase is the mode its
    step was taken in."""
    rows = np.flatnonzero(phase == SLIP)
    if rows.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(rows) > 1)
    firsts = np.r_[rows[0], rows[breaks + 1]]
    lasts = np.r_[rows[breaks], rows[-1]]
    return [(max(int(a) - 1, 0), int(b)) for a, b in zip(firsts, lasts, strict=True)]


def _second_difference(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """y'' by second divided differences at the inner rows, the ends taking their
    neighbour's."""
    if t.size < 3:
        return np.zeros_like(y)
    slope = np.diff(y) / np.diff(t)
    inner = 2.0 * np.diff(slope) / (t[2:] - t[:-2])
    return np.r_[inner[0], inner, inner[-1]]


def energy_balance(run, first: int, last: int) -> tuple[float, float, float, float]:
    """(spring work, dissipation, change of kinetic energy, balance error) of Eq. 1 over the
    rows first..last, by the trapezoid rule over the accepted steps.

    m dV/dt = sigma + kappa Delta times V: the spring's work int kappa Delta V dt equals the
    dissipation -int sigma V dt plus Delta(m V^2/2).
    """
    s, p = run.series, run.parameters
    rows = slice(first, last + 1)
    t, V = s.t[rows], s.V[rows]
    work = float(np.trapezoid(p["kappa"] * s.Delta[rows] * V, t))
    dissipation = float(-np.trapezoid(s.sigma[rows] * V, t))
    kinetic = 0.5 * p["m"] * float(V[-1] ** 2 - V[0] ** 2)
    return work, dissipation, kinetic, work - dissipation - kinetic


def energy_tolerance(
    run, first: int, last: int, rtol: float, inv_beta: float, restarts: np.ndarray
) -> float:
    """What the balance error of :func:`energy_balance` may reach, from the integrator's rtol.

    The balance error of a step, (h/2)(P_n + P_{n+1}) - Delta(m V^2/2) with P = F V the net
    power (F = sigma + kappa Delta = m dV/dt), has these parts:

    * the trapezoid rule's own error on the smooth trajectory, (h^3/12)|P''| (P'' from the
      stored rows by second divided differences);
    * the integrator's: a step's F/m is the derivative its BDF formula implies, which differs
      from the trajectory's by LTE_V/(beta h), so each step adds m |V| LTE_V/beta; the error
      control holds LTE_V <= rtol (|V| + V_tr) (the step's estimate, at most 1);
    * at a restart (``restarts[n]``: the step from row n is the first after a switch, where
      the law of F changes, the m_eff of Eqs. 1/5 or the reduced model's Eq. 9 against its
      linear regime), F may change faster than the step resolves, and the start (backward
      Euler in the PDE, extrapolated backward Euler in the reduced model) is first order in
      F: (h/2) max|V| |F_{n+1} - F_n|, backward Euler's local error times the momentum.

    Their sum over the steps bounds the error (no cancellation assumed).
    """
    s, p = run.series, run.parameters
    rows = slice(first, last + 1)
    t, V = s.t[rows], s.V[rows]
    force = s.sigma[rows] + p["kappa"] * s.Delta[rows]
    curvature = np.abs(_second_difference(t, force * V))
    h = np.diff(t)
    quadrature = np.sum(h**3 / 12.0 * np.maximum(curvature[1:], curvature[:-1]))
    speed = np.abs(V[1:])
    integration = inv_beta * rtol * p["m"] * np.sum(speed * (speed + p["V_tr"]))
    jump = 0.5 * h * np.maximum(np.abs(V[1:]), np.abs(V[:-1])) * np.abs(np.diff(force))
    start = np.sum(jump[restarts[first:last]])
    return float(quadrature + integration + start)


def check_energy(run, rtol: float, inv_beta: float, restarts=None) -> list[tuple[float, float]]:
    """Every slip's (balance error, tolerance), each error asserted within its tolerance.

    A slip's first step restarts the integrator; ``restarts`` marks other rows whose step
    does (see :func:`energy_tolerance`)."""
    n = run.series.t.size
    restarts = np.zeros(n, dtype=bool) if restarts is None else restarts.copy()
    out = []
    for first, last in slip_windows(run.series.extra["phase"]):
        restarts[first] = True
        error = energy_balance(run, first, last)[3]
        tol = energy_tolerance(run, first, last, rtol, inv_beta, restarts)
        assert abs(error) <= tol, f"energy balance off by {error:.3g} > {tol:.3g} in a slip"
        out.append((error, tol))
    return out


def switch_values(run) -> np.ndarray:
    """Each row's stick/slip switch value (:mod:`stickslip.continuum.plate`) in the mode of
    its step: |V| - V_tr in stick, max(|V|, |V_held|) - V_tr in slip, with the velocity the
    layer would hold the plate at, V_held = kappa Delta I/mu_f = -kappa Delta V/sigma (Eq. 4
    gives I)."""
    s, p = run.series, run.parameters
    speed = np.abs(s.V)
    with np.errstate(divide="ignore", invalid="ignore"):
        held = np.abs(np.where(s.sigma != 0, -p["kappa"] * s.Delta * s.V / s.sigma, 0.0))
    slip = s.extra["phase"] == SLIP
    return np.where(slip, np.maximum(speed, held), speed) - float(p["V_tr"])


def check_switch_record(run, landing: float) -> None:
    """A step taken in stick ends with the plate slower than V_tr (either way), one in slip
    with it or the velocity the layer would hold it at no slower; a step after which the
    phase changes ends just past the switch (within ``landing`` times max(1, |switch value|
    at the step's start), the tolerance of :func:`stickslip.continuum.stepping.land_on_switch`).
    """
    phase = run.series.extra["phase"].astype(int)
    g = switch_values(run)
    switched = np.r_[phase[1:] != phase[:-1], False]
    inner = ~switched
    inner[0] = False  # the start: its phase is the initial state's
    assert np.all(g[inner & (phase == STICK)] < 0), "a stuck plate moved at V_tr or faster"
    assert np.all(g[inner & (phase == SLIP)] >= 0), "a slip step ended held below V_tr"
    ends = np.flatnonzero(switched)
    tol = landing * np.maximum(1.0, np.abs(g[np.maximum(ends - 1, 0)]))
    onto_slip = phase[ends] == STICK
    assert np.all(g[ends][onto_slip] > 0) and np.all(g[ends][~onto_slip] < 0), "not crossed"
    assert np.all(np.abs(g[ends]) <= tol), "a switch step did not end on the switch"


def check_step_count(run, rtol: float) -> float:
    """No more rejected than accepted steps, and attempts per unit time below
    (4.5 rtol)^(-1/3) (1/eps + omega): what resolving the model's two time scales, Eq. 2's
    relaxation eps and the plate's 1/omega, would take with steps at which BDF2's error
    (2/9)(h/tau)^3 on a mode of time scale tau is rtol, all the time. Returns the attempts
    per unit time over that bound."""
    p, attrs = run.parameters, run.attrs
    accepted, rejected = attrs["n_steps"], attrs["n_rejected"]
    assert rejected <= accepted, f"{rejected} rejected steps for {accepted} accepted"
    per_time = (accepted + rejected) / float(run.series.t[-1] - run.series.t[0])
    omega = math.sqrt(p["kappa"] / p["m"])
    bound = (4.5 * rtol) ** (-1.0 / 3.0) * (1.0 / p["eps"] + omega)
    assert per_time <= bound, f"{per_time:.4g} steps per unit time, bound {bound:.4g}"
    return per_time / bound


def expected_regimes(run) -> tuple[tuple[str, ...], int | None]:
    """The regimes the analysis may give by the switch record, and its number of events
    (None where the record leaves it open).

    The record's slips in which the plate moves forward at V_tr or faster (the analysis sees
    no other), joined by the chatter rule (:func:`stickslip.analysis.slips.detect_slips`):
    the analysis ends a slip where the plate last moved forward at V_tr, and it rests from
    there to the next onset for the time at |V| < V_tr (the model may stay in slip longer:
    swinging back, or slow while the layer cannot yet hold the plate, Eq. 6). A rest of the
    merge gap between two forward swings inside one of the model's slips would split it for
    the analysis: the number is then left open.
    """
    s = run.series
    V_tr, gap = float(run.parameters["V_tr"]), default_merge_gap(run)
    speed = np.abs(s.V)
    windows = [(a, b) for a, b in slip_windows(s.extra["phase"]) if s.V[a : b + 1].max() >= V_tr]
    if not windows:
        return ("stuck",), 0
    moving = [a + int(np.flatnonzero(s.V[a : b + 1] >= V_tr)[-1]) for a, b in windows]
    onsets = [float(s.t[a]) for a, _ in windows]
    ends = [float(s.t[k]) for k in moving]
    rests = [
        time_below(s.t[k : a + 1], speed[k : a + 1], V_tr, s.t[k], s.t[a])
        for k, (a, _) in zip(moving[:-1], windows[1:], strict=True)
    ]
    if time_below(s.t[moving[-1] :], speed[moving[-1] :], V_tr, ends[-1], s.t[-1]) < gap:
        ends[-1] = math.nan  # the run ends in (or just after) this slip
    merged = merge_close(windows, onsets, ends, rests, gap)
    inner = [
        time_below(s.t[r1 : r2 + 1], speed[r1 : r2 + 1], V_tr, s.t[r1], s.t[r2])
        for a, b in windows
        for r1, r2 in pairwise(a + np.flatnonzero(s.V[a : b + 1] >= V_tr))
        if r2 > r1 + 1
    ]
    if max(inner, default=0.0) >= gap:
        return ("stick-slip", "sliding", "oscillating sliding"), None
    if len(merged) == 1 and math.isnan(merged[0][3]):
        return ("sliding", "oscillating sliding"), 1
    return ("stick-slip",), len(merged)


def check_run(run, rtol: float, inv_beta: float, landing: float, restarts=None) -> dict:
    """The properties every run has (see the module docstring); returns what was measured.
    ``restarts``: as for :func:`check_energy`."""
    s = run.series
    for name in ("t", "V", "sigma", "Delta", "F", "x"):
        assert np.all(np.isfinite(getattr(s, name))), name
    stuck = s.extra["phase"] == STICK  # Eq. 6: the held plate moves the way the spring pulls
    round_off = 1e-12 * max(1.0, float(np.max(np.abs(s.V))))  # Newton's tolerance on V
    against = s.V[stuck] * np.sign(s.Delta[stuck])
    assert np.all(against >= -round_off), "a held plate moved against the spring"
    power = s.sigma * s.V  # Eqs. 4, 6: sigma I = -mu_f V, so the layer only dissipates
    assert np.all(power <= 1e-12 * max(1.0, float(np.max(np.abs(power)))))
    check_switch_record(run, landing)
    energy = check_energy(run, rtol, inv_beta, restarts)
    steps = check_step_count(run, rtol)
    regimes, n_events = expected_regimes(run)
    stats = slip_statistics(run)
    assert stats["regime"] in regimes
    assert n_events is None or stats["n_slips_total"] == n_events
    phase = s.extra["phase"]
    restuck = bool(np.any((phase[:-1] == SLIP) & (phase[1:] == STICK)))
    return {
        "energy": energy,
        "steps": steps,
        "slipped": bool(np.any(phase == SLIP)),
        "restuck": restuck,
    }


def check_pde(run, p: ContinuumParameters, noise: Noise) -> dict:
    """:func:`check_run` and the bounds on rho."""
    found = check_run(run, PDE_CONTROL.rtol, INV_BETA["pde"], LANDED)
    s = run.series
    surface = s.extra["rho_surface"]
    profiles = run.profiles.rho
    assert np.all(np.isfinite(surface)) and np.all(np.isfinite(profiles))
    assert surface.max() <= 1.0 and profiles.max() <= 1.0
    delta_max = float(np.max(np.abs(s.sigma))) / p.m
    rho_1 = fluid_roots(delta_max, p)[0] if delta_max > p.delta_star else 1.0
    one_step = noise.rate * float(np.diff(s.t).max())
    assert surface.min() >= rho_1 - one_step
    assert profiles.min() >= rho_1 - one_step - 2.0**-24  # float32 profiles
    return found


# --- the PDE -------------------------------------------------------------------------------


def _report(capsys, model: str, outcomes: list[dict]) -> None:
    """Print what the search saw, and fail if too few examples slipped."""
    slipped = sum(o["slipped"] for o in outcomes)
    restuck = sum(o["restuck"] for o in outcomes)
    worst_energy = max((abs(e) / tol for o in outcomes for e, tol in o["energy"]), default=0.0)
    with capsys.disabled():
        print(
            f"\n{model} over the box: {slipped} of {len(outcomes)} examples slipped, {restuck} "
            f"re-stuck and loaded again; energy balance error up to {worst_energy:.2g} of its "
            f"tolerance; steps up to {max(o['steps'] for o in outcomes):.2g} of their bound"
        )
    assert slipped >= MIN_SLIPPED * len(outcomes)
    assert restuck >= MIN_RESTUCK * slipped, f"only {restuck} of {slipped} slips ended"


# the plate slowed through V_tr on a still fluid layer with the spring compressed: the switch
# rule stuck it there, and Eq. 6 threw it back at V = -3.99 (a stuck plate at 4000 V_tr, its
# kinetic energy from nothing); now it reverses under inertia and sticks once the layer holds
# it (continuum.plate)
BACKWARD_OVERSHOOT = {
    "V0": 0.18301266513603076,
    "kappa": 15.066809682293261,
    "m": 8.068543109752529,
    "eps": 0.14727339795187092,
    "noise_rate": 8.12e-10,
}


def _pde_search(capsys, examples: int) -> None:
    outcomes = []

    @settings(max_examples=examples, suppress_health_check=[HealthCheck.too_slow], **SEARCH)
    @given(box=BOX)
    @example(box=BACKWARD_OVERSHOOT)
    # short slips (between such backward "sticks") whose balance error came from their first
    # step, backward Euler without an error estimate, which the tolerance left out (now in it)
    @example(
        box={"V0": 1.0, "kappa": 10**1.6875, "m": 10**0.75, "eps": 10**-1.625, "noise_rate": 0.01}
    )
    def through_a_slip(box):
        p, noise = _params(box), Noise(rate=box["noise_rate"])
        outcomes.append(check_pde(run_pde_example(p, noise), p, noise))

    through_a_slip()
    _report(capsys, "PDE", outcomes)


@pytest.mark.parametrize("examples", [36, pytest.param(400, marks=pytest.mark.slow)])
def test_pde_over_the_parameter_box(capsys, examples):
    _pde_search(capsys, EXAMPLES or examples)


@settings(max_examples=EXAMPLES or 6, **SEARCH)
@given(box=QUIET_BOX)
# a short slip whose balance error came from its first step, as in the box search's second
# example
@example(
    box={"V0": 10**-0.5, "kappa": 10.005564585291795, "m": 10.045073642544626, "eps": 10**-0.5}
)
# the model ends a slip once the layer holds the plate, the analysis where it last moved
# forward at V_tr: a stick just under the merge gap for the one was a rest just over it for the
# other (the expectation now measures the rest as the analysis does)
@example(box={"V0": 1.0, "kappa": 5 + 1e-15, "m": 5 + 1e-15, "eps": 0.3830210375584734})
@example(box={"V0": 1.0, "kappa": 10**0.71875, "m": 10**0.71875, "eps": 10**-0.421875})
def test_pde_without_noise(box):
    """No noise: a layer perturbed by 1e-6 slips as a noisy one does, and rho stays within
    [rho_1, 1] exactly."""
    p = _params(box)
    found = check_pde(run_pde_example(p, Noise(rate=0.0), deficit=1e-6), p, Noise(rate=0.0))
    assert found["slipped"]


def test_pde_frozen_without_noise():
    """No noise and rho = 1 exactly: the solid is a fixed point (unstable past the stuck
    threshold, but nothing perturbs it), so the plate never moves however loaded."""
    p = ContinuumParameters(V0=0.1, kappa=2.7, m=20.0, eps=0.02)
    n = int(round(p.Ly / DY)) + 1
    initial = {"rho": np.ones(n), "Delta": 2.0 * _pde_preload(p), "V": 0.0}
    run = _run_quietly(run_pde, p, Noise(rate=0.0), t_end=50.0, dy=DY, initial=initial)
    assert np.all(run.series.V == 0.0) and np.all(run.series.extra["rho_surface"] == 1.0)
    assert np.all(run.profiles.rho == 1.0)
    assert slip_statistics(run)["regime"] == "stuck"


CORNERS = [
    {"V0": V0, "kappa": kappa, "m": m, "eps": eps}
    for V0 in (1e-5, 1.0)
    for kappa in (0.5, 50.0)
    for m in (5.0, 100.0)
    for eps in (0.005, 0.5)
]
PAPER_NOISE = Noise.paper()


@pytest.mark.parametrize("corner", CORNERS, ids=lambda c: "-".join(f"{v:g}" for v in c.values()))
def test_pde_box_corners(corner):
    """The box's 16 corners at the paper's noise, which random draws rarely reach."""
    p = _params(corner)
    assert check_pde(run_pde_example(p, PAPER_NOISE), p, PAPER_NOISE)["slipped"]


# --- the reduced model ---------------------------------------------------------------------


def _valid_cut_off(p: ContinuumParameters, noise_rate: float, xi_c: float) -> bool:
    try:
        ReducedFrontModel(p, noise_rate, xi_c)
    except ParameterError:
        return False
    return True


def reduced_cut_off(p: ContinuumParameters, noise_rate: float) -> float | None:
    """The cut-off must separate the regimes (the model refuses it otherwise): the smallest
    valid one of 1e-2 * 2^k, as a user would raise it after the model's message."""
    candidates = DEFAULT_XI_C * 2.0 ** np.arange(12)
    return next((float(x) for x in candidates if _valid_cut_off(p, noise_rate, x)), None)


def run_reduced_example(p: ContinuumParameters, noise_rate: float, xi_c: float, xi0=None):
    """The reduced model preloaded near its onset (lambda(sigma) at the preload rate), from
    xi at the unloaded layer's noise floor (or ``xi0``), through a slip."""
    model = ReducedFrontModel(p, noise_rate, xi_c)
    growth = _preload_growth(p)
    ratio = brentq(lambda d: model.growth_rate(d * p.m) - growth, 0.0, 10.0, xtol=1e-10)
    floor = model.nu / -model.growth_rate(0.0)
    xi0 = min(floor, 0.5 * xi_c) if xi0 is None else xi0
    t_end = _run_length(p, growth, xi0 if noise_rate == 0 else _noise_seed(noise_rate, growth))
    initial = {"Delta": ratio * p.m / p.kappa, "V": 0.0, "xi": xi0}
    return _run_quietly(
        run_reduced, p, Noise(rate=noise_rate), t_end=t_end, xi_c=xi_c, initial=initial
    )


def check_reduced(run, p: ContinuumParameters) -> dict:
    """:func:`check_run` (landing: the reduced stepper's 0.1 rtol) and xi in [0, m/2]."""
    rtol = REDUCED_CONTROL.rtol
    xi = run.series.extra["xi"]
    front = xi >= float(run.parameters["xi_c"])
    regime_switch = np.r_[False, front[1:] != front[:-1]]  # the row a step landed on xi_c
    found = check_run(run, rtol, INV_BETA["reduced"], 0.1 * rtol, regime_switch)
    assert np.all(np.isfinite(xi)) and np.all(xi >= 0) and np.all(xi <= p.m / 2)
    return found


# the default cut-off lies within 10 noise floors of strong noise: refused, and 0.04 chosen
STRONG_NOISE = {"V0": 1.0, "kappa": 1.0, "m": 10**0.75, "eps": 0.1, "noise_rate": 1e-2}


def check_reduced_slip(run, model: ReducedFrontModel) -> bool:
    """Whether the run slipped; if not, the creep of the stuck layer (Eq. 6) must have
    unloaded the spring below the solid's instability (lambda(sigma) < 0 at the end), as a
    stiff spring on a light plate does when the linear layer creeps before it reaches V_tr."""
    s = run.series
    slipped = bool(np.any(s.extra["phase"] == SLIP))
    if not slipped:
        assert model.growth_rate(float(s.sigma[-1])) < 0, "stuck, and still growing at the end"
    return slipped


def _reduced_search(capsys, examples: int) -> None:
    outcomes = []

    @settings(max_examples=examples, suppress_health_check=[HealthCheck.too_slow], **SEARCH)
    @given(box=BOX)
    @example(box=STRONG_NOISE)
    # a preloaded layer that could not hold the spring started in stick above V_tr, where no
    # switch is ever crossed (now it starts in slip); the noise above the box, as found
    @example(box={"V0": 1.0, "kappa": 1.0, "m": 100.0, "eps": 0.1, "noise_rate": 0.1})
    def through_a_slip(box):
        p = _params(box)
        xi_c = reduced_cut_off(p, box["noise_rate"])
        assume(xi_c is not None)  # noise so strong that no front can form: outside the model
        run = run_reduced_example(p, box["noise_rate"], xi_c)
        found = check_reduced(run, p)
        found["slipped"] = check_reduced_slip(run, ReducedFrontModel(p, box["noise_rate"], xi_c))
        outcomes.append(found)

    through_a_slip()
    _report(capsys, "reduced model", outcomes)


@pytest.mark.parametrize("examples", [40, pytest.param(1000, marks=pytest.mark.slow)])
def test_reduced_model_over_the_parameter_box(capsys, examples):
    _reduced_search(capsys, EXAMPLES or examples)


def test_strong_noise_example_raises_the_cut_off():
    """The explicit example above runs (it is not discarded): the default is refused and a
    larger cut-off chosen."""
    p = _params(STRONG_NOISE)
    assert not _valid_cut_off(p, STRONG_NOISE["noise_rate"], DEFAULT_XI_C)
    assert reduced_cut_off(p, STRONG_NOISE["noise_rate"]) == pytest.approx(0.04)


@settings(max_examples=EXAMPLES or 20, **SEARCH)
@given(box=QUIET_BOX)
# explosive growth: one step crossed both V_tr and xi_c, and the step was landed on the
# later switch, or not landed at all (now the earlier one is landed on, or the step retried)
@example(box={"V0": 1.0, "kappa": 10.0, "m": 10.0, "eps": 10**-1.5})
@example(box={"V0": 1.0, "kappa": 10**0.75, "m": 10**0.75, "eps": 0.01})
# the first step after the front formed (xi crossing xi_c, where Eq. 9 takes over from the
# linear regime) jumps over the fast rise of F, outside a balance tolerance that left the
# restart out (now in it)
@example(
    box={
        "V0": 0.026104891912397177,
        "kappa": 14.171091588590096,
        "m": 20.670191237232668,
        "eps": 0.01556192509667391,
    }
)
def test_reduced_model_without_noise(box):
    """No noise: xi = 1e-300 (the unloaded layer's floor at machine precision) grows into
    a slip as under noise."""
    p = _params(box)
    assert check_reduced(run_reduced_example(p, 0.0, DEFAULT_XI_C, xi0=1e-300), p)["slipped"]


CREEPING_CORNER = {"V0": 1e-5, "kappa": 50.0, "m": 5.0, "eps": 0.5}
"""The one corner whose reduced model does not slip: the stiffest spring on the lightest plate
at the slowest pull and the slowest front, whose linear layer creeps (Eq. 6) and unloads the
spring below the solid's instability before the plate reaches V_tr."""


@pytest.mark.parametrize("corner", CORNERS, ids=lambda c: "-".join(f"{v:g}" for v in c.values()))
def test_reduced_box_corners(corner):
    """Every corner but the creeping one slips; that one ends stuck and no longer growing."""
    p = _params(corner)
    xi_c = reduced_cut_off(p, PAPER_NOISE.rate)
    run = run_reduced_example(p, PAPER_NOISE.rate, xi_c)
    check_reduced(run, p)
    slipped = check_reduced_slip(run, ReducedFrontModel(p, PAPER_NOISE.rate, xi_c))
    assert slipped == (corner != CREEPING_CORNER)


# --- the balance check itself ----------------------------------------------------------------


def test_energy_check_fails_on_a_wrong_stress_or_inertia():
    """The tolerance catches a stress off by 0.1 % (a layer that dissipated a little more
    than Eq. 4 says), and, over the slip's acceleration (onset to peak V), a plate without
    inertia (the kinetic energy left out)."""
    p = ContinuumParameters(V0=0.01, kappa=2.7, m=20.0, eps=0.02)
    run = run_pde_example(p, PAPER_NOISE)
    rtol, inv_beta = PDE_CONTROL.rtol, INV_BETA["pde"]
    (first, last), *_ = slip_windows(run.series.extra["phase"])
    peak = first + int(np.argmax(run.series.V[first : last + 1]))
    restarts = np.zeros(run.series.t.size, dtype=bool)
    restarts[first] = True
    for end in (last, peak):
        work, dissipation, kinetic, error = energy_balance(run, first, end)
        tol = energy_tolerance(run, first, end, rtol, inv_beta, restarts)
        assert abs(error) <= tol
        assert abs(work - 1.001 * dissipation - kinetic) > 2 * tol
    assert abs(work - dissipation) > 10 * tol


def test_cut_off_refused_where_no_front_can_form():
    """The earlier box's noise (up to 1e-2 per step of 0.01, a rate of 1) found a cut-off too
    deep for the front law, with which xi switched between the two laws without end: the
    model refuses every cut-off there now, as no front can form under that noise."""
    p = ContinuumParameters(V0=1.0, kappa=1.0, m=10**0.75, eps=0.01)
    rate = Noise.from_per_step(0.01, NOISE_STEP).rate
    with pytest.raises(ParameterError, match="xi_c"):
        ReducedFrontModel(p, rate, DEFAULT_XI_C)
    assert reduced_cut_off(p, rate) is None
