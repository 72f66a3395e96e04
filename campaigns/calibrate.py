"""The calibration campaign (``stickslip calibrate``): the MD runs of the calibration scenes
(:mod:`stickslip.orchestrate.calibration`) side by side, then the fits of the continuum
constants of Eqs. 2-4 (:mod:`stickslip.analysis.calibration`), each with its standard error,
into a calibration file (:mod:`stickslip.core.calibration_file`) and one figure per fit.

The runs (:func:`default_runs`):

* ``uniform``: the stress cell, 400 grains under Lx = 30 (a layer ~13 d_p deep) between two
  grain walls without gravity, the normal load P = 20 (the stick-slip plate's m), delta
  stepped 0.1 -> 0.46 -> 0.15 in 20 steps of 15 time units (300 in all): rho_*, delta_*, A
  and the edges of bistability from the steady states, eps from the relaxation after the
  steps between two fluid states;
* ``sliding-m{m}-V{V0}``: the plate at controlled speed V0 = 0.1, 0.3, 1 over 600 grains
  under Lx = 30 (~20 d_p), masses m = 10, 20, 40, 40 time units each: mu_f, q from the
  depth profiles of all nine, D from each one's rho(y).

Each run is a file ``DIR/runs/{kind}-{KEY}.h5``, KEY a hash of what determines it
(:func:`stickslip.orchestrate.calibration.scene_key`: the scene, its packing's key, its deck
template); a complete one is read, never run again, so a campaign started again in the same
folder runs only what is missing (an interrupted run starts over: calibration runs keep no
checkpoints, they last minutes). Every run is a process of its own (``stickslip
calibration-run``; LAMMPS's contact history); the packings they need are prepared first, one
task each. Both kinds of task run in a local process pool (default, one per core) or on a
Dask cluster (``scheduler``: "local" or an address, whose workers see DIR and the packing
cache at the same paths), with a line on standard error as each run ends.

Measured costs (one run per core, two side by side on a 2-core machine shared with other
work, load average 3-6, so some 30 % noise): 3.3e-3 s of wall time per grain and time unit,
the median of the default campaign's ten runs (range 2.0e-3 to 4.1e-3; LAMMPS's own time
97-99 % of it: reading the contacts and binning them cost 1-3 %), :data:`COST_PER_GRAIN_TIME`,
by which :func:`estimated_cost` sizes a campaign. So the stress cell (400 grains, 300 time
units) takes about 7 minutes (measured 468 s), a sliding run (600 grains, 40) 50-100 s; the
packings, once (cached), 38 s (400 grains) and 70-170 s (600 grains, m = 10-40). The default
campaign took 839 s with ``--jobs 2`` (235 s of it the four packings), the fits 7 s; the
quick one about a minute with its packing.

What the default campaign found (seed 1, this machine): the layer held up to delta = 0.34,
failed at 0.37 and flowed down to 0.25, froze at 0.22 (a window of bistability 0.25-0.34,
measured; the steady part of the failing step, still accelerating, was marked run away);
the flowing layer's rho, the fraction of non-sliding contacts, is 0.91-0.94 and nearly flat
in delta, so the form of Eq. 2's fluid root fits it badly (rho_* 0.931 +- 0.015, delta_*
and A at their bounds, reduced chi^2 35). Eq. 3 holds across the nine sliding runs with
q = 5.06 +- 0.25, mu_f = (5.0 +- 3.3)e-4 (reduced chi^2 4.5: rho near 1 makes (1 - rho)^q
small); D = 0.055 +- 0.010; eps is barely resolved (one step's relaxation time within the
profiles' reach: 0.010 +- 0.015).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from stickslip.analysis import calibration as fits
from stickslip.analysis.figures import calibration as figures
from stickslip.campaigns.sweep import check_backend
from stickslip.campaigns.sweep_dask import connect
from stickslip.core.atomic import write_text_atomic
from stickslip.core.calibration_file import CalibratedConstant, write_calibration
from stickslip.core.runformat import Profiles, Run, RunFileError, read_run, remove_temporaries
from stickslip.core.validation import ParameterError, raise_problems
from stickslip.orchestrate.calibration import (
    SLIDING_MODEL,
    Scene,
    SlidingScene,
    StressCell,
    run_in_process,
    scene_key,
    scene_to_json,
)
from stickslip.orchestrate.engine import LammpsError
from stickslip.orchestrate.packing import ensure_packing, packing_key
from stickslip.orchestrate.parameters import MDParameters

GATE = "gate"
"""Name prefix of the sliding runs that no fit uses (:data:`GATE_PAIRS`)."""
CALIBRATION_FILE = "calibration.toml"
EDGE_CALIBRATION_FILE = "calibration-edges.toml"
"""The same constants with A from the measured failure of the solid (:func:`edge_matched_A`)
instead of the fluid branch's least squares: Eq. 2's form made to fail where the MD does."""
RECORD = "campaign.json"
MASSES = (10.0, 20.0, 40.0)
SPEEDS = (0.1, 0.3, 1.0)
SLIDING_TIME = 40.0
CELL_SEEDS = (1, 2, 3)
"""The stress cell's packings: the edges' and the fluid branch's errors come from their
spread."""
CELL_DWELLS = (15.0, 30.0)
"""Each packing's cell is stepped twice, at these times per step [sqrt(d_p/g)]: a state
that is still changing over a step shows as a difference between the two."""
GATE_PAIRS = ((15.0, 0.2), (25.0, 0.15), (30.0, 0.5))
"""(m, V0) of the sliding runs no fit uses: the calibrated continuum's steady sliding is held
against them (the gate), beside the nine the fits use."""
QUICK_GRAINS, QUICK_BOX = 200, 20.0
QUICK_DELTAS = (0.1, 0.34, 0.38, 0.42, 0.38, 0.34, 0.3, 0.1)
QUICK_STEP_TIME, QUICK_SLIDING_TIME, QUICK_INTERVAL = 2.0, 4.0, 0.08
QUICK_SPEEDS = (0.3, 1.0)
COST_PER_GRAIN_TIME = 3.3e-3
"""Measured wall time per grain and time unit of a calibration scene [s] (module docstring):
what :func:`estimated_cost` sizes a campaign by."""


@dataclass(frozen=True)
class CalibrationRun:
    """One run of the campaign: its name (``uniform``, ``sliding-m20-V0.3``, ...) and scene."""

    name: str
    scene: Scene

    @property
    def estimated_cost(self) -> float:
        """Its expected wall time, grains x duration x :data:`COST_PER_GRAIN_TIME` [s]."""
        md = self.scene.md
        return COST_PER_GRAIN_TIME * md.grains * self.scene.n_steps * md.time_step


def default_runs(settings: dict | None = None, quick: bool = False) -> list[CalibrationRun]:
    """The campaign's runs (module docstring): the scenes' defaults
    (:mod:`stickslip.orchestrate.calibration`) with ``settings`` (MDParameters fields: the
    grains and contacts, seed, dt) over their packings' parameters.

    ``quick``: a smoke version of seconds per run, 200 grains under Lx = 20 for both scenes
    (one packing): eight stress steps of 2 time units (five of them fluid, enough for the
    fit of the fluid branch) and two sliding runs (m = 20, V0 = 0.3 and 1) of 4, profiles
    every 0.08. Its constants are not meant to be used.

    Raises
    ------
    ParameterError
        Settings the campaign sets itself (m, V0, t_end) or out of range, one line each,
        before anything runs.
    """
    given = dict(settings or {})
    raise_problems(
        f"settings hold {name!r}: the campaign sets it"
        for name in ("m", "V0", "t_end")
        if name in given
    )
    cell, sliding = StressCell(), SlidingScene()
    if quick:
        small = {"grains": QUICK_GRAINS, "Lx": QUICK_BOX, **given}
        cell = StressCell(
            md=replace(cell.md, **small), deltas=QUICK_DELTAS, step_time=QUICK_STEP_TIME
        )
        md = replace(
            sliding.md, **small, sample_interval=QUICK_INTERVAL, profile_interval=QUICK_INTERVAL
        )
        speeds, masses, duration = QUICK_SPEEDS, (md.m,), QUICK_SLIDING_TIME
    else:
        cell = replace(cell, md=replace(cell.md, **given))
        md = replace(sliding.md, **given)
        speeds, masses, duration = SPEEDS, MASSES, SLIDING_TIME
    if quick:
        runs = [CalibrationRun(f"uniform-seed{cell.md.seed}", cell)]
    else:
        seeds = (given["seed"],) if "seed" in given else CELL_SEEDS
        runs = [
            CalibrationRun(
                f"uniform-seed{seed}-T{dwell:g}",
                replace(cell, md=replace(cell.md, seed=seed), step_time=dwell),
            )
            for seed in seeds
            for dwell in CELL_DWELLS
        ]
    pairs = [(m, V0) for m in masses for V0 in speeds]
    for m, V0 in pairs + ([] if quick else list(GATE_PAIRS)):
        scene = SlidingScene(md=replace(md, m=m), V0=V0, t_end=duration)
        kind = "sliding" if (m, V0) in pairs else GATE
        runs.append(CalibrationRun(f"{kind}-m{m:g}-V{V0:g}", scene))
    return runs


def estimated_cost(runs: Sequence[CalibrationRun]) -> float:
    """The runs' expected wall time, one after the other [s] (packings not included)."""
    return sum(r.estimated_cost for r in runs)


# ------------------------------------------------------------------ running
def run_path(folder: Path, run: CalibrationRun) -> Path:
    """``folder/runs/{kind}-{KEY}.h5``."""
    return folder / "runs" / f"{run.scene.kind}-{scene_key(run.scene)}.h5"


def _complete(path: Path) -> bool:
    try:
        return read_run(path).complete
    except RunFileError:
        return False


def _prepare(md_json: str, cache: str | None) -> str | None:
    """Prepare (or find) one packing (a task of the backends); None, or why it failed (a
    message: LAMMPS's errors do not survive the way back from a worker as exceptions)."""
    try:
        ensure_packing(MDParameters(**json.loads(md_json)), Path(cache) if cache else None)
    except LammpsError as err:
        return str(err)
    return None


@contextmanager
def _backend(jobs: int | None, scheduler: str | None, workers: int | None) -> Iterator[Callable]:
    """``each(function, work)``: the calls ``function(*args)`` for every ``args`` of
    ``work``, in the process pool or on the Dask cluster, yielded as (index, future) in the
    order they finish."""
    if scheduler is None:
        with ProcessPoolExecutor(max_workers=jobs or os.cpu_count() or 1) as pool:

            def each(function, work):
                futures = {pool.submit(function, *args): i for i, args in enumerate(work)}
                for future in as_completed(futures):
                    yield futures[future], future

            yield each
        return
    from distributed import as_completed as finished

    with connect(scheduler, workers) as client:

        def each(function, work):
            futures = [client.submit(function, *args, pure=False) for args in work]
            index = {f.key: i for i, f in enumerate(futures)}
            for future in finished(futures):
                yield index[future.key], future

        yield each


@dataclass
class CampaignResult:
    """The runs of a campaign: each run's file (by name), what was reused, what failed."""

    paths: dict[str, Path]
    reused: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    wall_time_s: dict[str, float] = field(default_factory=dict)


def run_campaign(
    runs: Sequence[CalibrationRun],
    folder: str | os.PathLike,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    cache: str | os.PathLike | None = None,
    say: Callable[[str], None] = lambda text: None,
) -> CampaignResult:
    """Bring every run of ``runs`` to a complete file in ``folder/runs`` (reusing those there).

    Backends as the sweeps' (:func:`stickslip.campaigns.sweep.check_backend`): a process pool
    of ``jobs`` processes (default: the cores), or ``scheduler`` ("local" with ``workers``
    processes, or an address). ``say`` gets a line as each run ends. A run that fails is
    recorded in the result with its message; the others go on.
    """
    check_backend(jobs, scheduler, workers)
    folder = Path(folder).resolve()
    (folder / "runs").mkdir(parents=True, exist_ok=True)
    recorded = _recorded(folder)
    paths = {}
    for r in runs:  # a recorded file of the same scene needs no key (no LAMMPS) to be found
        scene, file = recorded.get(r.name, (None, None))
        same = scene == json.loads(scene_to_json(r.scene)) and _complete(folder / file)
        paths[r.name] = folder / file if same else run_path(folder, r)
    record = {
        r.name: {
            "scene": json.loads(scene_to_json(r.scene)),
            "file": paths[r.name].relative_to(folder).as_posix(),
        }
        for r in runs
    }
    write_text_atomic(folder / RECORD, json.dumps(record, indent=1, sort_keys=True))
    cache = str(Path(cache).resolve()) if cache else None
    result = CampaignResult(paths)
    todo = [r for r in runs if not _complete(result.paths[r.name])]
    result.reused = [r.name for r in runs if r not in todo]
    for name in result.reused:
        say(f"{name}: complete in {result.paths[name].name} (reused)")
    if not todo:
        return result
    packings: dict[str, list[CalibrationRun]] = {}
    for r in todo:
        packings.setdefault(packing_key(r.scene.md), []).append(r)
    start = time.perf_counter()
    with _backend(jobs, scheduler, workers) as each:
        keys = list(packings)
        work = [(json.dumps(asdict(packings[key][0].scene.md)), cache) for key in keys]
        for done, (i, future) in enumerate(each(_prepare, work), 1):
            failure, elapsed = future.result(), time.perf_counter() - start
            state = f"failed: {failure}" if failure else "ready"
            say(f"packing {keys[i]} {state} ({done}/{len(work)}), {elapsed:.0f} s")
            if failure:
                for r in packings[keys[i]]:
                    result.failed[r.name] = f"its packing failed: {failure}"
        todo = [r for r in todo if r.name not in result.failed]
        say(f"{len(todo)} runs, about {estimated_cost(todo):.0f} s of work (one after the other)")
        work = [(r.scene, str(result.paths[r.name]), cache) for r in todo]
        for done, (i, future) in enumerate(each(run_in_process, work), 1):
            name = todo[i].name
            try:
                result.wall_time_s[name] = future.result()
                state = f"{result.wall_time_s[name]:.0f} s"
            except RuntimeError as err:
                result.failed[name] = str(err)
                state = f"failed: {err}"
            say(f"{done}/{len(todo)} {name}: {state} ({time.perf_counter() - start:.0f} s in all)")
    remove_temporaries(folder / "runs")  # left by writers killed mid-write; none runs now
    return result


def _recorded(folder: Path) -> dict[str, tuple[dict, str]]:
    """The campaign record of ``folder``: run name -> (its scene as JSON data, its file
    relative to the folder); empty where there is none."""
    try:
        record = json.loads((folder / RECORD).read_text())
        return {name: (entry["scene"], entry["file"]) for name, entry in record.items()}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def recorded_runs(folder: str | os.PathLike) -> dict[str, Path]:
    """The run files a campaign in ``folder`` recorded, by run name (what
    :func:`fit_campaign` takes; reading the record needs no LAMMPS)."""
    folder = Path(folder)
    return {name: folder / file for name, (_, file) in _recorded(folder).items()}


# ------------------------------------------------------------------ fitting
@dataclass
class Calibration:
    """What the fits gave: the constants with their errors, the derived edge, the figures,
    the constants that could not be fitted (name -> reason), and how the fluid branch's other
    forms fit beside Eq. 2's (:func:`stickslip.analysis.calibration.compare_forms`)."""

    constants: list[CalibratedConstant] = field(default_factory=list)
    derived: list[CalibratedConstant] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    missing: dict[str, str] = field(default_factory=dict)
    file: Path | None = None
    edge_file: Path | None = None
    form_verdict: str = ""


def _weighted_mean(values, errors) -> tuple[float, float, float, float]:
    """Inverse-variance weighted mean of two or more independent estimates, its standard
    error times max(1, sqrt(reduced chi^2)) (the fits' covariance rule), the reduced chi^2
    and the rms of the estimates about the mean."""
    v, e = np.asarray(values, dtype=float), np.asarray(errors, dtype=float)
    w = 1.0 / e**2
    mean = float(np.sum(w * v) / np.sum(w))
    chi2 = float(np.sum(w * (v - mean) ** 2) / (v.size - 1))
    se = math.sqrt(1.0 / float(np.sum(w))) * math.sqrt(max(1.0, chi2))
    return mean, se, chi2, float(np.sqrt(np.mean((v - mean) ** 2)))


FIT_ERRORS = (ValueError, RuntimeError)
"""What a fit raises on data it cannot fit: ParameterError (too few points, errors not
positive, ...), and the solvers' ValueError (LinAlgError among them) or RuntimeError."""


def _reason(err: Exception) -> str:
    """One line: a ParameterError's problems, or the solver's message."""
    return (
        "; ".join(err.problems) if isinstance(err, ParameterError) else " ".join(str(err).split())
    )


def _usable(fit: fits.FitResult, name: str) -> bool:
    """Whether the fit's estimate of ``name`` has a finite, positive standard error (a fit
    whose Jacobian vanished, e.g. a relaxation the samples do not resolve, has none)."""
    se = fit.standard_errors[name]
    return math.isfinite(fit.values[name]) and math.isfinite(se) and se > 0


def _pooled(name: str, fit: str, estimates: list, runs: list[str]) -> CalibratedConstant:
    """One constant from several fits (``estimates``: FitResults holding ``name``)."""
    if len(estimates) == 1:
        return fits.calibrated_constants(estimates[0], fit, runs, (name,))[0]
    mean, se, chi2, rms = _weighted_mean(
        [f.values[name] for f in estimates], [f.standard_errors[name] for f in estimates]
    )
    return CalibratedConstant(
        name=name,
        value=mean,
        standard_error=se,
        fit=fit,
        reduced_chi2=chi2,
        rms=rms,
        runs=tuple(runs),
        note=(
            f"inverse-variance weighted mean of {len(estimates)} fits (their reduced chi2: "
            + ", ".join(f"{f.reduced_chi2:.3g}" for f in estimates)
            + "); reduced_chi2 and rms: the estimates about their mean"
        ),
    )


def _gapless(name: str, run: Run, say: Callable[[str], None]) -> Run:
    """The run without the profile snapshots that have a bin with no contact or no grain in
    it (rho or v undefined: nan), which the fits' means cannot take. They are rare: the
    plate lifted by a dilating layer for a moment, its first bin empty."""
    prof = run.profiles
    ok = np.isfinite(prof.rho).all(axis=1) & np.isfinite(prof.v).all(axis=1)
    if ok.all():
        return run
    say(f"{name}: {int((~ok).sum())} of {ok.size} profiles have empty bins, left out")
    kept = Profiles(y=prof.y, t=prof.t[ok], rho=prof.rho[ok], v=prof.v[ok])
    return replace(run, profiles=kept)


def _leading_bins(profile: fits.SlidingProfile) -> fits.SlidingProfile:
    """The profile down to its last bin before the first one whose rho never changed (every
    contact stuck in every sample: standard error 0, which the fits refuse, and no flow)."""
    stuck = np.flatnonzero(~(profile.rho_sem > 0))
    n = int(stuck[0]) if stuck.size else profile.y.size
    return replace(
        profile,
        y=profile.y[:n],
        rho=profile.rho[:n],
        rho_sem=profile.rho_sem[:n],
        strain_rate=profile.strain_rate[:n],
        strain_rate_sem=profile.strain_rate_sem[:n],
    )


def _stress_steps(run: Run, source: str) -> tuple[fits.StressSteps, np.ndarray]:
    """The steady states of the uniform-delta run, and a mask of those that did not run away.
    A step whose layer rho never changed (every contact stuck throughout: standard error 0)
    is on the solid branch, which the fit leaves out; its error is set to the smallest
    positive float, which the fit's check of its inputs accepts."""
    steady = run.parameters.get("steady_fraction", 0.5)
    span = float(run.parameters["step_time"])
    steps = fits.stress_steps(run, settling_time=(1.0 - steady) * span, source=source)
    held = np.ones(steps.delta.size, dtype=bool)
    held[np.asarray(run.parameters.get("runaway_steps", []), dtype=int)] = False
    floor = np.where(steps.rho_sem > 0, steps.rho_sem, np.finfo(float).tiny)
    return replace(steps, rho_sem=floor), held


def fit_campaign(
    paths: dict[str, Path], folder: str | os.PathLike, say: Callable[[str], None] = print
) -> Calibration:
    """Fit the constants on the campaign's run files; write the calibration file and the
    figures into ``folder`` (``calibration.toml``, ``figures/``), replacing those of a fit
    made before.

    The fluid branch (rho_*, delta_*, A, and delta_c derived) on the steady steps of the
    ``uniform`` run that did not run away; mu_f, q on the steady profiles of every sliding
    run; D on each sliding run's rho(y) and eps on each step of the uniform run between two
    fluid states (both with the constants before held fixed), each pooled over its fits by
    an inverse-variance weighted mean. A fit that cannot be made (too few points, another
    missing) leaves its constants out, with the reason in ``missing``.
    """
    folder = Path(folder)
    out = Calibration()
    runs = {
        name: _gapless(name, read_run(path), say) for name, path in paths.items() if path.exists()
    }
    sources = {
        name: str(path.resolve().relative_to(folder.resolve())) for name, path in paths.items()
    }
    figs = folder / "figures"
    stale = [folder / CALIBRATION_FILE, folder / EDGE_CALIBRATION_FILE]
    stale += [*figs.glob("*.png"), *figs.glob("*.pdf")]
    for path in stale:  # a fit made before, which this one may not make again
        path.unlink(missing_ok=True)
    fluid = _fit_fluid(runs.get("uniform"), sources.get("uniform", ""), figs, out, say)
    profiles, depths = {}, {}
    for name, run in runs.items():
        if run.model != SLIDING_MODEL:
            continue
        try:
            profiles[name] = _leading_bins(fits.sliding_profile(run, source=sources[name]))
        except FIT_ERRORS as err:
            say(f"{name}: left out of the fits ({_reason(err)})")
            continue
        # the modelled layer of Eq. 2 reaches the bottom row, below the bins left out
        depths[name] = run.profiles.y.size * run.parameters["bin_width"]
    law = _fit_law(profiles, sources, figs, out)
    if fluid is not None and law is not None:
        _fit_D(profiles, depths, sources, fluid, law, figs, out)
    if fluid is not None:
        _fit_eps(runs["uniform"], sources["uniform"], fluid, figs, out)
    if out.constants:
        out.file = write_calibration(folder / CALIBRATION_FILE, out.constants, out.derived)
    if fluid is not None and fluid.failure_edges:
        out.edge_file = _write_edge_variant(folder / EDGE_CALIBRATION_FILE, fluid, out, say)
    return out


def _write_edge_variant(
    path: Path, fluid: fits.FluidBranchFit, out: Calibration, say
) -> Path | None:
    """The calibration with A moved to the value that puts delta_c at the first measured
    failure of the solid (rho_*, delta_* and the other fits as they are: D and eps were
    fitted with the least-squares A, which the note says)."""
    v = fluid.fit.values
    edge = fluid.failure_edges[0]
    try:
        A, A_se = fits.edge_matched_A(v["rho_star"], v["delta_star"], edge)
    except ParameterError as err:
        say(f"no edge-matched variant: {_reason(err)}")
        return None
    held = [c.name for c in out.constants if c.name in ("D", "eps")]
    note = (
        f"A from the solid's measured failure between delta = {edge[0]:g} and {edge[1]:g} "
        f"(delta_c at its midpoint), not from the fluid branch (least squares: A = "
        f"{v['A']:.4g})"
        + (f"; {' and '.join(held)} fitted with the least-squares A" if held else "")
    )
    constants = [
        replace(c, value=A, standard_error=A_se, fit="failure_edge", note=note)
        if c.name == "A"
        else c
        for c in out.constants
    ]
    derived = [
        replace(c, value=0.5 * sum(edge), standard_error=0.5 * (edge[1] - edge[0]) / math.sqrt(3))
        if c.name == "delta_c"
        else c
        for c in out.derived
    ]
    say(f"uniform: edge-matched A = {A:.4g} +- {A_se:.2g} (delta_c = {0.5 * sum(edge):g})")
    return write_calibration(path, constants, derived)


def _fit_fluid(run, source, figs, out: Calibration, say) -> fits.FluidBranchFit | None:
    names = ("rho_star", "delta_star", "A")
    if run is None:
        out.missing.update(dict.fromkeys(names, "no uniform-delta run"))
        return None
    try:
        steps, held = _stress_steps(run, source)
        result = fits.fit_fluid_branch(steps.delta[held], steps.rho[held], steps.rho_sem[held])
    except FIT_ERRORS as err:
        out.missing.update(dict.fromkeys(names, _reason(err)))
        return None
    out.constants += fits.calibrated_constants(result.fit, "fluid_branch", [source])
    try:
        forms = fits.compare_forms(steps.delta[held], steps.rho[held], steps.rho_sem[held])
        verdict = forms.verdict
    except FIT_ERRORS as err:  # the power law needs more points than Eq. 2's form
        verdict = f"other forms not compared ({_reason(err)})"
    say(f"uniform: fluid branch, {verdict}")
    out.form_verdict = verdict
    if math.isfinite(result.delta_c):
        out.derived.append(
            CalibratedConstant(
                name="delta_c",
                value=result.delta_c,
                standard_error=result.delta_c_se,
                fit="fluid_branch",
                reduced_chi2=result.fit.reduced_chi2,
                rms=result.fit.rms,
                runs=(source,),
                note="upper edge of bistability of Eq. 2's form, from rho_*, delta_*, A; "
                f"measured failures {list(result.failure_edges)}, refreezes "
                f"{list(result.refreeze_edges)}; forms of the fluid branch: {verdict}",
            )
        )
    away = np.flatnonzero(~held)
    if away.size:
        say(f"uniform: steps {away.tolist()} ran away, left out of the fluid-branch fit")
    out.figures += figures.fluid_branch_figure(
        steps.delta[held], steps.rho[held], steps.rho_sem[held], result, figs / "fluid_branch"
    )
    return result


def _fit_law(profiles, sources, figs, out: Calibration) -> fits.ConstitutiveFit | None:
    if not profiles:
        out.missing.update(dict.fromkeys(("mu_f", "q"), "no sliding runs"))
        return None
    try:
        result = fits.fit_constitutive_law(list(profiles.values()))
    except FIT_ERRORS as err:
        out.missing.update(dict.fromkeys(("mu_f", "q"), _reason(err)))
        return None
    used = [sources[name] for name in profiles]
    out.constants += fits.calibrated_constants(result.fit, "constitutive_law", used)
    out.figures += figures.constitutive_figure(
        list(profiles.values()), result, figs / "constitutive_law"
    )
    return result


def _fit_D(profiles, depths, sources, fluid, law, figs, out: Calibration) -> None:
    constants = {k: fluid.fit.values[k] for k in ("rho_star", "delta_star", "A")}
    estimates, used, problems = [], [], []
    for name, prof in profiles.items():
        try:
            result = fits.fit_diffusion(
                prof.y,
                prof.rho,
                prof.rho_sem,
                prof.sigma,
                prof.m,
                **constants,
                sigma_sem=prof.sigma_sem,
                V0=prof.V0,
                mu_f=law.fit.values["mu_f"],
                q=law.fit.values["q"],
                Ly=depths[name],
            )
        except FIT_ERRORS as err:
            problems.append(f"{name}: {_reason(err)}")
            continue
        if not _usable(result.fit, "D"):
            problems.append(f"{name}: D = {result.fit.values['D']:.4g} without a finite error")
            continue
        out.figures += figures.diffusion_figure(
            prof.y, prof.rho, prof.rho_sem, result, figs / f"diffusion_{name}"
        )
        if result.fit.reduced_chi2 > fits.MAX_DIFFUSION_CHI2:
            problems.append(
                f"{name}: at the measured |sigma| = {prof.sigma:.3g} Eq. 2's stationary profile "
                f"misses the data (reduced chi2 {result.fit.reduced_chi2:.3g} > "
                f"{fits.MAX_DIFFUSION_CHI2:g})"
            )
            continue
        estimates.append(result.fit)
        used.append(sources[name])
    if not estimates:
        out.missing["D"] = "; ".join(problems) or "no sliding runs"
        return
    out.constants.append(_pooled("D", "diffusion", estimates, used))


def _fit_eps(run: Run, source: str, fluid, figs, out: Calibration) -> None:
    """eps from each step between two fluid states, pooled. A fit counts only if its
    relaxation time tau = eps/f_rho(rho_1) lies between the profiles' spacing and the
    step's length: a faster relaxation happened between two profiles (eps only bounded
    above), a slower one not within the step (bounded below); their errors mean nothing."""
    rho_star = fluid.fit.values["rho_star"]
    steps, held = _stress_steps(run, source)
    flowing = held & (steps.rho <= fits.SOLID_RHO)
    estimates, problems = [], []
    for k in range(1, steps.delta.size):
        if not (flowing[k - 1] and flowing[k]) or steps.delta[k] == steps.delta[k - 1]:
            continue
        try:
            data = fits.relaxation_after_step(run, k, source=source)
            result = fits.fit_relaxation(data.t, data.rho, data.rho_sem, rho_star, data.t_step)
        except FIT_ERRORS as err:
            problems.append(f"step {k}: {_reason(err)}")
            continue
        if not _usable(result.fit, "eps"):
            problems.append(
                f"step {k}: eps = {result.fit.values['eps']:.4g} without a finite error"
            )
            continue
        spacing, span = float(np.median(np.diff(data.t))), float(data.t[-1] - data.t_step)
        if not spacing <= result.tau <= span:
            problems.append(
                f"step {k}: relaxation time tau = {result.tau:.3g} outside what the step "
                f"resolves, [{spacing:.3g}, {span:.3g}] (the profiles' spacing, the step)"
            )
            continue
        estimates.append(result.fit)
        out.figures += figures.relaxation_figure(
            data.t, data.rho, data.rho_sem, result, figs / f"relaxation_step{k}"
        )
    if not estimates:
        out.missing["eps"] = "; ".join(problems) or "no step between two fluid states"
        return
    out.constants.append(_pooled("eps", "relaxation", estimates, [source]))


def print_constants(result: Calibration, stream=sys.stdout) -> None:
    """One line per constant: value +- standard error, the fit and its reduced chi^2."""
    for c in (*result.constants, *result.derived):
        stream.write(
            f"{c.name:<11} {c.value:>12.5g} +- {c.standard_error:<10.3g} "
            f"({c.fit}, reduced chi2 {c.reduced_chi2:.3g})\n"
        )
    for name, reason in result.missing.items():
        stream.write(f"{name:<11} not fitted: {reason}\n")
    if result.form_verdict:
        stream.write(f"fluid branch: {result.form_verdict}\n")
