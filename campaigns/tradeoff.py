"""What each knob that costs time buys: the error of the observables users ask for against
the cost, for the continuum models (the MD rows come from ``studies/md_tradeoff.py``).

Two scenes at the paper's parameters (m = 20, kappa = 2.7, noise rate 1e-4):

* stick-slip at V0 = 0.01, run for :func:`stick_slip_t_end` (the first slip and two more;
  the statistics leave the first out): period, slip duration, onset stress ratio |sigma|/m,
  deflection drop and V_m (the mean peak plate velocity of a slip);
* steady sliding at V0 = 0.5: the stress ratio |sigma|/m.

(The observables of :data:`stickslip.analysis.observables.TRADEOFF`, read from the registry.)

Knobs: for the PDE the grid dy (at the finest time control, rtol 1e-6), the adaptive
tolerance rtol (at dy = 0.1), fixed time steps dt (at dy = 0.1, the noise as a rate, so
the physics is the same at every dt), two cheap combinations, and the noise's seed (the
spread over seeds is the floor below which no resolution helps); the reduced model's rtol
(its error is measured against the PDE's reference: the model's error, not its
integrator's); for sliding the direct solver's dy
(:func:`stickslip.continuum.sliding.steady_sliding`),
the reduced model's closed form and a PDE run to steady state.

The reference of each observable is the Richardson extrapolation dy -> 0 (second order) of
the two finest grids; the time error left at rtol 1e-6 is the difference to rtol 1e-5,
stated in ``reference_from``. Costs, measured in the same run: wall seconds per simulated
time unit for the stick-slip answers, wall seconds to the answer for steady sliding (a
state: a direct solve, or a run to steady state). The runs go one at a time unless ``jobs``
asks for more at once (:func:`continuum_tradeoff`, ``stickslip tradeoff --jobs``), which
inflates every cost by the sharing of the cores.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from stickslip.analysis import observables
from stickslip.analysis.slips import slip_statistics
from stickslip.campaigns import registry
from stickslip.campaigns.backend import as_finished
from stickslip.continuum.order_parameter import DEFAULT_DY
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.core.paper import NOISE_RATE
from stickslip.core.tradetable import settings_text

STICK_SLIP = ContinuumParameters()
SLIDING = ContinuumParameters(V0=0.5)
NOISE = Noise(rate=NOISE_RATE)
SLIDING_T_END = 150.0
(SLIDING_OBSERVABLE,) = observables.traded(observables.SLIDING)
"""The study's one steady-sliding observable (the stress ratio, which a steady state gives);
its stick-slip ones are the registry's (:func:`stickslip.analysis.observables.traded`)."""
FINE_RTOL = 1e-6


def stick_slip_t_end(p: ContinuumParameters, slips: int = 2) -> float:
    """A run long enough for the first slip and ``slips`` more (the statistics leave the
    first out): 1.1 (t_1 + slips T) with the first onset t_1 = 0.37 m/(kappa V0) (the
    spring loaded to |sigma|/m = 0.37 from rest) and the period T = 0.14 m/(kappa V0) +
    1.2 pi sqrt(m/kappa) (reloading a drop of 0.14 m/kappa, plus the slip): 552 at the
    paper's parameters, V0 = 0.01 and two slips."""
    load = p.m / (p.kappa * p.V0)
    period = 0.14 * load + 1.2 * math.pi * math.sqrt(p.m / p.kappa)
    return 1.1 * (0.37 * load + slips * period)


@dataclass(frozen=True)
class Resolution:
    """One run's model and resolution; ``settings`` are the run's keyword values."""

    model: str
    knob: str
    knob_value: float
    settings: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Study:
    """The series of resolutions of the stick-slip and sliding scenes."""

    pde_dy: tuple[float, ...] = (0.4, 0.2, 0.1, 0.05)
    pde_rtol: tuple[float, ...] = (1e-3, 1e-4, 1e-5)
    pde_dt: tuple[float, ...] = (0.04, 0.02, 0.01, 0.005)
    pde_cheap: tuple[tuple[float, float], ...] = ((0.4, 1e-3), (0.2, 1e-4))
    reduced_rtol: tuple[float, ...] = (1e-2, 1e-3, 1e-4)
    # further BDF orders of the reduced model (its default is 3), at rtol 1e-4
    reduced_orders: tuple[int, ...] = (2,)
    pde_seeds: tuple[int, ...] = (1, 2, 3)
    # (V0, kappa) of further stick-slip scenes with the models' errors at their defaults
    other_scenes: tuple[tuple[float, float], ...] = ((0.003, 2.7), (0.03, 2.7), (0.01, 10.0))
    sliding_dy: tuple[float, ...] = (0.4, 0.2, 0.1, 0.05, 0.025)
    sliding_t_end: float = SLIDING_T_END

    def stick_slip_runs(self) -> list[Resolution]:
        runs = [Resolution("pde", "dy", dy, {"dy": dy, "rtol": FINE_RTOL}) for dy in self.pde_dy]
        runs += [
            Resolution("pde", "rtol", rtol, {"dy": DEFAULT_DY, "rtol": rtol})
            for rtol in self.pde_rtol
        ]
        runs += [Resolution("pde", "dt", dt, {"dy": DEFAULT_DY, "dt": dt}) for dt in self.pde_dt]
        runs += [
            Resolution("pde", "dy+rtol", dy, {"dy": dy, "rtol": rtol})
            for dy, rtol in self.pde_cheap
        ]
        runs += [Resolution("reduced", "rtol", rtol, {"rtol": rtol}) for rtol in self.reduced_rtol]
        runs += [
            Resolution("reduced", "order", order, {"rtol": 1e-4, "order": order})
            for order in self.reduced_orders
        ]
        runs += [
            Resolution("pde", "seed", seed, {"dy": DEFAULT_DY, "rtol": 1e-5, "seed": seed})
            for seed in self.pde_seeds
        ]
        return runs

    def other_scene_runs(self) -> list[Resolution]:
        """At the further scenes: the reference pair, the defaults, a cheap PDE, a seed."""
        return [
            Resolution("pde", "dy", DEFAULT_DY, {"dy": DEFAULT_DY, "rtol": FINE_RTOL}),
            Resolution("pde", "dy", 0.05, {"dy": 0.05, "rtol": FINE_RTOL}),
            Resolution("pde", "rtol", 1e-5, {"dy": DEFAULT_DY, "rtol": 1e-5}),
            Resolution("pde", "dy+rtol", 0.4, {"dy": 0.4, "rtol": 1e-3}),
            Resolution("pde", "seed", 1, {"dy": DEFAULT_DY, "rtol": 1e-5, "seed": 1}),
            Resolution("reduced", "rtol", 1e-4, {"rtol": 1e-4}),
        ]


QUICK = Study(
    pde_dy=(0.4, 0.2),
    pde_rtol=(),
    pde_dt=(),
    pde_cheap=(),
    reduced_rtol=(1e-3,),
    reduced_orders=(),
    pde_seeds=(),
    other_scenes=(),
    sliding_dy=(0.4, 0.2, 0.1),
)
"""A small study (seconds) with the same structure, for tests and a first look."""


def time_run(resolution: Resolution, p: ContinuumParameters, noise: Noise, t_end: float, **kw):
    """The registered model's run at the resolution's settings (``seed`` among them, or 0)."""
    model = registry.get(resolution.model)
    settings = dict(resolution.settings)
    seed = int(settings.pop("seed", 0) or 0)
    kinds = {o.name: o.type for o in model.options}
    settings = {k: kinds[k](v) if v is not None else v for k, v in settings.items()}
    return model.run(p, noise, model.settings(settings), t_end=t_end, seed=seed, **kw)


def run_stick_slip(
    resolution: Resolution, p: ContinuumParameters, noise: Noise, t_end: float
) -> tuple[dict, float]:
    """Stick-slip answers of one model and resolution: ({observable: value}, wall s)."""
    run = time_run(resolution, p, noise, t_end)
    stats = slip_statistics(run)
    measured = observables.traded(observables.STICK_SLIP)
    answers = {name: float(stats[o.mean_key]) for name, o in measured.items()}
    return answers, run.wall_time_s


def sliding_stress(resolution: Resolution, p: ContinuumParameters, t_end: float) -> tuple:
    """The steady-sliding stress ratio |sigma|/m: (value, wall s, simulated time). A model
    with a steady state (a closed form or a direct solve) answers from it, others by a time
    run of ``t_end``, from rest."""
    model = registry.get(resolution.model)
    if model.steady_state is not None:
        start = time.perf_counter()
        state = model.steady_state(p, NOISE, model.settings(resolution.settings))
        value = math.nan if state is None else p.kappa * state["Delta"] / p.m
        return value, time.perf_counter() - start, 0.0
    run = time_run(resolution, p, NOISE, t_end)
    stats = slip_statistics(run)
    return float(stats[observables.get(SLIDING_OBSERVABLE).mean_key]), run.wall_time_s, t_end


def richardson(fine: float, coarse: float, ratio: float, order: float = 2.0) -> float:
    """The extrapolation h -> 0 of a quantity of the given order from h and h*ratio."""
    return fine + (fine - coarse) / (ratio**order - 1.0)


def _row(scene, res: Resolution, observable, value, reference, source, wall, t_span, cost):
    return {
        "scene": scene,
        "model": res.model,
        "knob": res.knob,
        "knob_value": res.knob_value,
        "settings": settings_text(res.settings),
        "observable": observable,
        "value": value,
        "reference": reference,
        "rel_error": abs(value - reference) / abs(reference) if reference else math.nan,
        "sem": 0.0,
        "reference_from": source,
        "wall_s": wall,
        "t_span": t_span,
        "cost": cost,
    }


@dataclass(frozen=True)
class _Run:
    """One run of the study, as it travels to a worker process: ``measure(resolution, p,
    *more)``, :func:`run_stick_slip` or :func:`sliding_stress`, whose result holds the wall
    seconds second."""

    measure: Callable[..., tuple]
    resolution: Resolution
    p: ContinuumParameters
    more: tuple


def _measured(run: _Run) -> tuple:
    """The run's measurement (in a worker process, or here for one job)."""
    return run.measure(run.resolution, run.p, *run.more)


def _scene(kind: str, p: ContinuumParameters) -> str:
    """The scene's name in the table, e.g. ``stick-slip V0=0.01 kappa=2.7``."""
    return f"{kind} V0={p.V0:g} kappa={p.kappa:g}"


_SHOWN = {run_stick_slip: ("stick-slip", 2), sliding_stress: ("sliding", 3)}
"""The scene kind of each measurement, and the decimals of its wall seconds as announced."""


def continuum_tradeoff(
    study: Study = Study(), announce: Callable[[str], None] = lambda text: None, *, jobs: int = 1
) -> list[dict]:
    """Run the study; the rows of the trade table (:mod:`stickslip.core.tradetable`), in the
    same order whatever the order the runs finish in.

    ``jobs`` runs go at once (:func:`stickslip.campaigns.backend.as_finished`); their wall
    seconds, the costs, are then measured with that many runs sharing the cores (default
    1: one at a time, each run's wall seconds its own)."""
    stick_slip = [(p, stick_slip_t_end(p), series) for p, series in _stick_slip_scenes(study)]
    sliding = _sliding_runs(study)
    runs = [
        _Run(run_stick_slip, res, p, (NOISE, t_end))
        for p, t_end, series in stick_slip
        for res in series
    ]
    runs += [_Run(sliding_stress, res, SLIDING, (study.sliding_t_end,)) for res in sliding]
    results = iter(_measure(runs, announce, jobs))
    rows = []
    for p, t_end, series in stick_slip:
        rows += _stick_slip_rows(p, t_end, [(res, *next(results)) for res in series])
    return rows + _sliding_rows(SLIDING, [(res, *next(results)) for res in sliding])


def _stick_slip_scenes(study: Study) -> list[tuple[ContinuumParameters, list[Resolution]]]:
    """The stick-slip scenes with their runs: the paper's with the study's series, then the
    further scenes with theirs."""
    further = [STICK_SLIP.replace(V0=V0, kappa=kappa) for V0, kappa in study.other_scenes]
    return [(STICK_SLIP, study.stick_slip_runs())] + [
        (p, study.other_scene_runs()) for p in further
    ]


def _measure(runs: list[_Run], announce: Callable[[str], None], jobs: int) -> list[tuple]:
    """The result of each run, in the order given; each announced as it finishes."""
    results: list[tuple] = [()] * len(runs)
    for i, future in as_finished(_measured, [(run,) for run in runs], jobs=jobs):
        results[i] = future.result()
        run = runs[i]
        kind, decimals = _SHOWN[run.measure]
        settings = settings_text(run.resolution.settings)
        wall = results[i][1]
        announce(f"{_scene(kind, run.p)}: {run.resolution.model} {settings}: {wall:.{decimals}f} s")
    return results


def _stick_slip_rows(
    p: ContinuumParameters, t_end: float, results: list[tuple[Resolution, dict, float]]
) -> list[dict]:
    """The rows of a stick-slip scene from its runs' (resolution, answers, wall s)."""
    scene = _scene("stick-slip", p)
    # the reference: Richardson in dy at the finest time control
    dy_series = [(r, a) for r, a, _ in results if r.knob == "dy"]  # the study's grid series
    by_dy = {r.knob_value: a for r, a in dy_series}
    reference_model = dy_series[0][0].model
    fine, coarse = sorted(by_dy)[:2]
    time_check = next(
        (
            a
            for r, a, _ in results
            if r.knob == "rtol" and r.model == reference_model and r.knob_value == 1e-5
        ),
        None,
    )
    rows = []
    for name in observables.traded(observables.STICK_SLIP):
        reference = richardson(by_dy[fine][name], by_dy[coarse][name], coarse / fine)
        source = f"pde dy->0 (Richardson, dy = {fine:g}, {coarse:g}; rtol {FINE_RTOL:g})"
        if time_check is not None and DEFAULT_DY in by_dy:
            left = abs(time_check[name] - by_dy[DEFAULT_DY][name]) / abs(reference)
            source += f"; rtol 1e-5 vs 1e-6 differ by {left:.1e}"
        for res, answers, wall in results:
            cost = wall / t_end
            rows.append(_row(scene, res, name, answers[name], reference, source, wall, t_end, cost))
    return rows


def _sliding_runs(study: Study) -> list[Resolution]:
    """The steady-sliding runs: the direct solver's grids, the reduced model's closed form
    and a PDE run to steady state."""
    runs = [Resolution("sliding", "dy", dy, {"dy": dy}) for dy in study.sliding_dy]
    return runs + [
        Resolution("reduced", "closed form", 0.0, {}),
        Resolution("pde", "run to steady state", DEFAULT_DY, {"dy": DEFAULT_DY, "rtol": 1e-5}),
    ]


def _sliding_rows(
    p: ContinuumParameters, results: list[tuple[Resolution, float, float, float]]
) -> list[dict]:
    """The rows of the sliding scene from its runs' (resolution, value, wall s, t_span)."""
    scene = _scene("sliding", p)
    by_dy = {r.knob_value: v for r, v, _, _ in results if r.knob == "dy"}  # the direct solver's
    fine, coarse = sorted(by_dy)[:2]
    reference = richardson(by_dy[fine], by_dy[coarse], coarse / fine)
    source = f"sliding solver dy->0 (Richardson, dy = {fine:g}, {coarse:g})"
    return [
        _row(scene, res, SLIDING_OBSERVABLE, value, reference, source, wall, t_span, wall)
        for res, value, wall, t_span in results
    ]
