"""Fitting the calibration campaign's runs (:mod:`stickslip.campaigns.calibrate`) into a
calibration file: the constants of Eqs. 2-4 with their covariance, at one sliding tolerance.

The fits (:mod:`stickslip.analysis.calibration`, :mod:`stickslip.analysis.cell`):

* **the fluid branch, jointly with the edges**: rho_*, delta_*, A from the steady fluid steps
  of every stress cell (several packings and dwell times), each point's error the block
  error and the between-cell scatter in quadrature, with the solid's failure and the fluid's
  freezing, pooled over the cells, as two more data (Eq. 2's form ties the branch to both).
  Steps enter only when steady (:class:`stickslip.analysis.cell.SteadinessCriteria`); the
  calibration says how many each criterion removed.
* **the constitutive law** (mu_f, q, with their covariance) on the steady profiles of the
  sliding runs that are not held out for the gate; q is fitted at each plate speed too, and
  where one q for all speeds is rejected (chi^2 of the per-speed values about their mean,
  p < :data:`RATE_TEST_P`) the covariance is scaled so that q's error takes in their spread
  (a stated systematic error).
* **D** on each sliding run's rho(y) with the measured stress held
  (:func:`stickslip.analysis.calibration.fit_diffusion`); undetermined where Eq. 2's
  stationary profile at that stress misses the data.
* **eps** on the relaxation after each step between two fluid states, in every cell, pooled;
  where no relaxation is resolved by the profiles, eps is bounded above by the fastest the
  profiles resolve (a one-sided interval).
* **the layer under gravity** (where the folder holds ``layer/``, an ensemble of stick-slip
  runs loading the sliding scene's layer from rest, ``studies/layer_yield.py``): the surface
  stress ratio of the first slide, pooled over the packings, and of the slips' ends (the
  layer's own edges, beside the cell's); and the noise rate of the continuum's perturbation
  from the stuck layer's deficit below the plate
  (:func:`stickslip.analysis.calibration.fit_noise_rate`, conditional on eps).
* **the gate**: the calibrated continuum's steady sliding (sigma/m at each run's m and V0)
  against every sliding run, the held-out ones apart (:func:`gate`), with its rho(y) against
  the MD's in the MD's depth bins (reported beside the line, not part of it).

rho is formed at the sliding tolerance asked (:mod:`stickslip.core.mobilisation`); the MD's
own rule, 1e-9, writes ``calibration.toml`` and ``figures/``, another tolerance TOL
``calibration-tolTOL.toml`` and ``figures-tolTOL/``.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.stats import chi2 as chi2_distribution

from stickslip.analysis import calibration as fits
from stickslip.analysis import cell
from stickslip.analysis.figures import calibration as figures
from stickslip.analysis.slips import detect_slips
from stickslip.analysis.statistics import summarize
from stickslip.campaigns import registry
from stickslip.campaigns.calibrate import GATE
from stickslip.continuum.parameters import ContinuumParameters, Noise, valid
from stickslip.continuum.sliding import SlidingSolveError
from stickslip.core.calibration_file import (
    CalibratedConstant,
    Gate,
    draw_constants,
    write_calibration,
)
from stickslip.core.mobilisation import TOLERANCES
from stickslip.core.paper import NOISE_RATE
from stickslip.core.runformat import Profiles, Run, at_tolerance, read_run
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.calibration import SLIDING_MODEL, STRESS_MODEL

FLUID = ("rho_star", "delta_star", "A")
SLIDING_TOLERANCES = (1e-9, 1e-2)
"""The tolerances a campaign is fitted at by default: the MD's own rule and a loose one."""
RATE_TEST_P = 0.05
"""One q for all plate speeds is rejected when its chi^2 test has p below this."""
GATE_RMS = 0.02
"""The gate's line: the rms of model - MD of sigma/m over the sliding runs, all and held
out, at most this. The MD's onset stress ratios of the cross-check's scenes lie within
0.34-0.37 (standard errors about 0.008): a flow curve off by more cannot place a slip's
stresses as finely as the MD tells its scenes apart."""
GATE_DRAWS = 30
"""Draws of the constants from their covariance for the model's error in the gate."""
FIT_ERRORS = (ValueError, RuntimeError)
"""What a fit raises on data it cannot fit: ParameterError (too few points, errors not
positive, ...), and the solvers' ValueError (LinAlgError among them) or RuntimeError."""


def file_names(tolerance: float) -> tuple[str, str]:
    """The calibration file and the figures folder of a fit at ``tolerance``."""
    if tolerance == TOLERANCES[0]:
        return "calibration.toml", "figures"
    return f"calibration-tol{tolerance:g}.toml", f"figures-tol{tolerance:g}"


@dataclass
class Calibration:
    """What the fits gave: the constants with their errors and covariance, the derived
    quantities (edges), the figures, the constants not fitted (name -> reason), the gate,
    and lines that say what each fit did (criteria, tests)."""

    constants: list[CalibratedConstant] = field(default_factory=list)
    derived: list[CalibratedConstant] = field(default_factory=list)
    covariance: dict[tuple[str, ...], np.ndarray] = field(default_factory=dict)
    figures: list[Path] = field(default_factory=list)
    missing: dict[str, str] = field(default_factory=dict)
    gates: dict[str, Gate] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    file: Path | None = None
    tolerance: float = TOLERANCES[0]

    def covariance_matrix(self) -> tuple[tuple[str, ...], np.ndarray] | None:
        """The fits' blocks as one block-diagonal matrix (fits taken as independent)."""
        names = tuple(n for block in self.covariance for n in block)
        if not names:
            return None
        matrix = np.zeros((len(names), len(names)))
        at = 0
        for block, cov in self.covariance.items():
            k = len(block)
            matrix[at : at + k, at : at + k] = cov
            at += k
        return names, matrix


# ------------------------------------------------------------------ helpers
def weighted_mean(values, errors) -> tuple[float, float, float, float]:
    """Inverse-variance weighted mean of two or more independent estimates, its standard
    error times max(1, sqrt(reduced chi^2)) (the fits' covariance rule), the reduced chi^2
    and the rms of the estimates about the mean."""
    v, e = np.asarray(values, dtype=float), np.asarray(errors, dtype=float)
    w = 1.0 / e**2
    mean = float(np.sum(w * v) / np.sum(w))
    chi2 = float(np.sum(w * (v - mean) ** 2) / (v.size - 1))
    se = math.sqrt(1.0 / float(np.sum(w))) * math.sqrt(max(1.0, chi2))
    return mean, se, chi2, float(np.sqrt(np.mean((v - mean) ** 2)))


def reason(err: Exception) -> str:
    """One line: a ParameterError's problems, or the solver's message."""
    return (
        "; ".join(err.problems) if isinstance(err, ParameterError) else " ".join(str(err).split())
    )


def usable(fit: fits.FitResult, name: str) -> bool:
    """Whether the fit's estimate of ``name`` has a finite, positive standard error (a fit
    whose Jacobian vanished, e.g. a relaxation the samples do not resolve, has none)."""
    se = fit.standard_errors[name]
    return math.isfinite(fit.values[name]) and math.isfinite(se) and se > 0


def pooled(name: str, fit: str, estimates: list, runs: list[str]) -> CalibratedConstant:
    """One constant from several fits (``estimates``: FitResults holding ``name``)."""
    if len(estimates) == 1:
        return fits.calibrated_constants(estimates[0], fit, runs, (name,))[0]
    mean, se, chi2, rms = weighted_mean(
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


def gapless(name: str, run: Run, say: Callable[[str], None]) -> Run:
    """The run without the profile snapshots that have a bin with no contact or no grain in
    it (rho or v undefined: nan), which the fits' means cannot take. They are rare: the
    plate lifted by a dilating layer for a moment, its first bin empty."""
    prof = run.profiles
    ok = np.isfinite(prof.rho).all(axis=1) & np.isfinite(prof.v).all(axis=1)
    if ok.all():
        return run
    say(f"{name}: {int((~ok).sum())} of {ok.size} profiles have empty bins, left out")
    counts = None if prof.mobilisation is None else prof.mobilisation[ok]
    kept = Profiles(y=prof.y, t=prof.t[ok], rho=prof.rho[ok], v=prof.v[ok], mobilisation=counts)
    return replace(run, profiles=kept)


def leading_bins(profile: fits.SlidingProfile) -> fits.SlidingProfile:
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


@dataclass(frozen=True)
class CellSteps:
    """One stress cell's steps: their steady states, which did not run away, and the
    judgement of their steadiness."""

    steps: fits.StressSteps
    held: np.ndarray
    judgement: cell.StepJudgement

    @property
    def kept(self) -> np.ndarray:
        """The steps that enter the fluid fit: fluid, steady, not run away."""
        return self.held & self.judgement.fluid & self.judgement.steady

    @property
    def brackets(self) -> tuple[tuple, tuple]:
        """The cell's failure and refreeze brackets (a run-away step is fluid)."""
        return fits.measured_edges(self.steps.delta, ~self.judgement.fluid)


def cell_steps(run: Run, source: str, criteria: cell.SteadinessCriteria) -> CellSteps:
    """The steps of a uniform-delta run, judged. A step whose layer rho never changed (every
    contact stuck throughout: standard error 0) is on the solid branch, which the fit leaves
    out; its error is set to the smallest positive float, which the fit's check of its inputs
    accepts."""
    fraction = float(run.parameters.get("steady_fraction", 0.5))
    span = float(run.parameters["step_time"])
    steps = fits.stress_steps(run, settling_time=(1.0 - fraction) * span, source=source)
    held = np.ones(steps.delta.size, dtype=bool)
    held[np.asarray(run.parameters.get("runaway_steps", []), dtype=int)] = False
    floor = np.where(steps.rho_sem > 0, steps.rho_sem, np.finfo(float).tiny)
    steps = replace(steps, rho_sem=floor)
    rho_t = fits.layer_rho(run, 1, source)
    return CellSteps(steps, held, cell.judge_steps(run, steps, rho_t, fraction, criteria))


# ------------------------------------------------------------------ the campaign's fit
def fit_campaign(
    paths: dict[str, Path],
    folder: str | os.PathLike,
    say: Callable[[str], None] = print,
    tolerance: float = TOLERANCES[0],
    criteria: cell.SteadinessCriteria | None = None,
) -> Calibration:
    """Fit the constants on the campaign's run files at the sliding ``tolerance``; write the
    calibration file and the figures into ``folder`` (:func:`file_names`), replacing those
    of a fit made before at the same tolerance (module docstring for the fits).

    Runs are told apart by their model (stress cells, sliding runs) and name (the held-out
    sliding runs start with ``gate``). A fit that cannot be made (too few points, another
    missing) leaves its constants out, with the reason in ``missing``.
    """
    folder = Path(folder)
    criteria = criteria or cell.SteadinessCriteria()
    out = Calibration(tolerance=tolerance)
    runs = {
        name: at_tolerance(gapless(name, read_run(path), say), tolerance)
        for name, path in paths.items()
        if path.exists()
    }
    sources = {
        name: str(path.resolve().relative_to(folder.resolve())) for name, path in paths.items()
    }
    file_name, figures_name = file_names(tolerance)
    figs = folder / figures_name
    for path in [folder / file_name, *figs.glob("*.png"), *figs.glob("*.pdf")]:
        path.unlink(missing_ok=True)  # a fit made before, which this one may not make again
    cells = {}
    for name, run in runs.items():
        if run.model == STRESS_MODEL:
            try:
                cells[name] = cell_steps(run, sources[name], criteria)
            except FIT_ERRORS as err:
                say(f"{name}: left out of the fits ({reason(err)})")
    fluid = _fit_fluid(cells, sources, figs, out, say)
    profiles, depths = {}, {}
    for name, run in runs.items():
        if run.model != SLIDING_MODEL:
            continue
        try:
            profiles[name] = leading_bins(fits.sliding_profile(run, source=sources[name]))
        except FIT_ERRORS as err:
            say(f"{name}: left out of the fits ({reason(err)})")
            continue
        # the modelled layer of Eq. 2 reaches the bottom row, below the bins left out
        depths[name] = run.profiles.y.size * run.parameters["bin_width"]
    fitted = {n: p for n, p in profiles.items() if not n.startswith(GATE)}
    law = _fit_law(fitted, sources, figs, out, say)
    if fluid is not None and law is not None:
        _fit_D(fitted, depths, sources, fluid, law, figs, out)
    if fluid is not None:
        _fit_eps({n: runs[n] for n in cells}, cells, sources, fluid, figs, out)
    layer = _layer_runs(folder / LAYER, tolerance)
    if layer:
        _fit_layer(layer, folder, fluid, out, say)
    values = {c.name: c.value for c in out.constants}
    if {"rho_star", "delta_star", "A", "mu_f", "q"} <= set(values):
        derived = {c.name for c in out.derived}
        for model, solver in GATED.items():
            wanted = set(registry.ROOTS_TERM) & registry.get(solver).option_names
            if wanted <= derived:
                out.gates[model] = gate(out, model, profiles, depths, sources, say)
    if out.constants:
        out.file = write_calibration(
            folder / file_name,
            out.constants,
            out.derived,
            covariance=out.covariance_matrix(),
            undetermined=out.missing,
            gates=out.gates,
            sliding_tolerance=tolerance,
        )
    return out


def _fit_fluid(cells: dict[str, CellSteps], sources, figs, out: Calibration, say):
    names = ("rho_star", "delta_star", "A")
    if not cells:
        out.missing.update(dict.fromkeys(names, "no uniform-delta run"))
        return None
    removed = {
        c: sum(s.judgement.removed(s.held)[c] for s in cells.values()) for c in cell.CRITERIA
    }
    fluid_steps = sum(int((s.held & s.judgement.fluid).sum()) for s in cells.values())
    kept = sum(int(s.kept.sum()) for s in cells.values())
    line = (
        f"fluid branch: {kept} of {fluid_steps} fluid steps in {len(cells)} cells steady; "
        + ", ".join(f"{c} removed {n}" for c, n in removed.items())
    )
    say(line)
    out.notes.append(line)
    failure = cell.pooled_edge({n: s.brackets[0] for n, s in cells.items()})
    refreeze = cell.pooled_edge({n: s.brackets[1] for n, s in cells.items()})
    points = cell.pooled_fluid_points({n: (s.steps, s.kept) for n, s in cells.items()})
    used = [sources[n] for n in cells]
    try:
        result = fits.fit_fluid_branch(
            points.delta,
            points.rho,
            points.rho_sem,
            failure=None if failure is None else (failure.value, failure.standard_error),
            refreeze=None if refreeze is None else (refreeze.value, refreeze.standard_error),
        )
    except FIT_ERRORS as err:
        out.missing.update(dict.fromkeys(names, reason(err)))
        return None
    _add_fit(out, result.fit, "fluid_branch", used)
    try:
        verdict = fits.compare_forms(points.delta, points.rho, points.rho_sem).verdict
    except FIT_ERRORS as err:  # the power law needs more points than Eq. 2's form
        verdict = f"other forms not compared ({reason(err)})"
    out.notes.append(f"forms of the fluid branch: {verdict}")
    say(f"fluid branch: {verdict}")
    between = f"between-cell scatter {points.between_cell_sd:.3g} added to each point's error"
    out.derived.append(
        _derived(
            "delta_c",
            result.delta_c,
            result.delta_c_se,
            result.fit,
            used,
            "upper edge of bistability of Eq. 2's form, from rho_*, delta_*, A (joint fit: "
            f"the measured edges are data); {between}",
        )
    )
    for name, edge in (("yield_edge", failure), ("freeze_edge", refreeze)):
        if edge is not None:
            out.derived.append(
                _derived(
                    name,
                    edge.value,
                    edge.standard_error,
                    result.fit,
                    [sources[c] for c in edge.cells],
                    "measured, pooled over cells (mean of the brackets' midpoints; error from "
                    f"their spread and width): brackets {list(edge.brackets)}; the roots "
                    "variant's edge",
                )
            )
    try:
        line = fits.fit_linear_branch(points.delta, points.rho, points.rho_sem)
    except FIT_ERRORS as err:
        out.notes.append(f"no linear fluid branch for the roots variant ({reason(err)})")
    else:
        for name, key in (("fluid_rho0", "rho_0"), ("fluid_slope", "slope")):
            out.derived.append(
                _derived(
                    name,
                    line.values[key],
                    line.standard_errors[key],
                    line,
                    used,
                    "the fluid branch as a line, rho_1 = fluid_rho0 - fluid_slope delta (the "
                    "roots variant's)",
                )
            )
    measured = [
        (f"measured {label}", edge.value, edge.standard_error)
        for label, edge in (("failure", failure), ("freezing", refreeze))
        if edge is not None
    ]
    out.figures += figures.fluid_branch_figure(
        points.delta, points.rho, points.rho_sem, result, figs / "fluid_branch", measured
    )
    return result


def _derived(name, value, se, fit, runs, note) -> CalibratedConstant:
    return CalibratedConstant(
        name=name,
        value=value,
        standard_error=se,
        fit="fluid_branch",
        reduced_chi2=fit.reduced_chi2,
        rms=fit.rms,
        runs=tuple(runs),
        note=note,
    )


def _add_fit(
    out: Calibration, fit: fits.FitResult, name: str, runs, names=None, note: str = ""
) -> None:
    """The fit's constants into the calibration: those on a bound with their one-sided
    interval (standard error nan, left out of the covariance), the rest with their block
    of the covariance."""
    chosen = list(fit.names if names is None else names)
    for c in fits.calibrated_constants(fit, name, runs, chosen):
        if c.name in fit.on_bound:
            c = replace(
                c,
                standard_error=math.nan,
                interval_95=fit.interval_95[c.name],
                note=f"on the fit's {fit.on_bound[c.name]} bound: its one-sided 95 % interval",
            )
        elif note:
            c = replace(c, note=note)
        out.constants.append(c)
    free = [n for n in chosen if n not in fit.on_bound]
    index = [fit.names.index(n) for n in free]
    if free:
        out.covariance[tuple(free)] = fit.covariance[np.ix_(index, index)]


def _fit_law(profiles, sources, figs, out: Calibration, say) -> fits.ConstitutiveFit | None:
    if not profiles:
        out.missing.update(dict.fromkeys(("mu_f", "q"), "no sliding runs"))
        return None
    try:
        result = fits.fit_constitutive_law(list(profiles.values()))
    except FIT_ERRORS as err:
        out.missing.update(dict.fromkeys(("mu_f", "q"), reason(err)))
        return None
    fit, note = result.fit, ""
    by_speed = {}
    for V0 in sorted({p.V0 for p in profiles.values()}):
        group = [p for p in profiles.values() if p.V0 == V0]
        try:
            by_speed[V0] = fits.fit_constitutive_law(group).fit
        except FIT_ERRORS:
            continue
    if len(by_speed) >= 2:
        q = np.array([f.values["q"] for f in by_speed.values()])
        se = np.array([f.standard_errors["q"] for f in by_speed.values()])
        mean, _, reduced, _ = weighted_mean(q, se)
        chi2 = reduced * (q.size - 1)
        p = float(chi2_distribution.sf(chi2, q.size - 1))
        parts = ", ".join(
            f"{f.values['q']:.3g} +- {f.standard_errors['q']:.2g} (V0 = {V0:g})"
            for V0, f in by_speed.items()
        )
        line = (
            f"q by plate speed: {parts}; one q: chi2 = {chi2:.3g} for {q.size - 1} dof, p = {p:.2g}"
        )
        if p < RATE_TEST_P:
            spread = float(np.std(q, ddof=1))
            var = fit.standard_errors["q"] ** 2
            factor = (var + spread**2) / var
            fit = replace(
                fit,
                covariance=fit.covariance * factor,
                standard_errors={n: s * math.sqrt(factor) for n, s in fit.standard_errors.items()},
            )
            line += (
                f": rejected, so q's error takes in the per-speed spread {spread:.3g} (a "
                "systematic error; the covariance scaled with it)"
            )
            note = line
        say(line)
        out.notes.append(line)
    _add_fit(out, fit, "constitutive_law", [sources[n] for n in profiles], note=note)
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
            problems.append(f"{name}: {reason(err)}")
            continue
        if not usable(result.fit, "D"):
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
    constant = pooled("D", "diffusion", estimates, used)
    out.constants.append(constant)
    out.covariance[("D",)] = np.array([[constant.standard_error**2]])


def _fit_eps(runs, cells, sources, fluid, figs, out: Calibration) -> None:
    """eps from each step between two fluid states of every cell, pooled. A fit counts only
    if its relaxation time tau = eps/f_rho(rho_1) lies between the profiles' spacing and the
    step's length; where every resolvable step relaxed faster than the profiles' spacing,
    eps is bounded above (tau < spacing): a one-sided interval."""
    rho_star = fluid.fit.values["rho_star"]
    estimates, problems, bounds, used = [], [], [], []
    for name, steps in cells.items():
        run, s = runs[name], steps.steps
        flowing = steps.held & steps.judgement.fluid
        for k in range(1, s.delta.size):
            if not (flowing[k - 1] and flowing[k]) or s.delta[k] == s.delta[k - 1]:
                continue
            try:
                data = fits.relaxation_after_step(run, k, source=sources[name])
                result = fits.fit_relaxation(data.t, data.rho, data.rho_sem, rho_star, data.t_step)
            except FIT_ERRORS as err:
                problems.append(f"{name} step {k}: {reason(err)}")
                continue
            spacing, span = float(np.median(np.diff(data.t))), float(data.t[-1] - data.t_step)
            r1 = result.fit.values["rho_end"]
            slope = (1.0 - r1) * (2.0 * rho_star - 2.0 * r1)  # f_rho at the new fluid state
            if result.tau < spacing:
                bounds.append(spacing * slope)
                problems.append(f"{name} step {k}: relaxed within one profile ({spacing:.3g})")
                continue
            if not (usable(result.fit, "eps") and result.tau <= span):
                problems.append(f"{name} step {k}: tau = {result.tau:.3g} not resolved")
                continue
            estimates.append(result.fit)
            used.append(sources[name])
            out.figures += figures.relaxation_figure(
                data.t, data.rho, data.rho_sem, result, figs / f"relaxation_{name}_step{k}"
            )
    if estimates:
        constant = pooled("eps", "relaxation", estimates, sorted(set(used)))
        out.constants.append(constant)
        out.covariance[("eps",)] = np.array([[constant.standard_error**2]])
    elif bounds:
        limit = float(np.median(bounds))
        out.constants.append(
            CalibratedConstant(
                name="eps",
                value=limit,
                standard_error=math.nan,
                fit="relaxation",
                reduced_chi2=math.nan,
                rms=math.nan,
                runs=tuple(sources[n] for n in cells),
                note=f"{len(bounds)} steps relaxed within one profile: eps is at most the "
                "fastest relaxation the profiles resolve (the median over those steps of "
                "spacing x f_rho(rho_1)); the value is that upper bound",
                interval_95=(0.0, limit),
            )
        )
    else:
        out.missing["eps"] = "; ".join(problems) or "no step between two fluid states"


# ------------------------------------------------------------------ the layer under gravity
LAYER = "layer"
"""The calibration folder's subfolder of stick-slip runs of the loaded layer (an ensemble
folder: ``seed*/segment000.h5``)."""


def _layer_runs(folder: Path, tolerance: float) -> dict[Path, Run]:
    return {
        path: at_tolerance(read_run(path), tolerance)
        for path in sorted(folder.glob("seed*/segment000.h5"))
    }


def _fit_layer(layer: dict[Path, Run], folder: Path, fluid, out: Calibration, say) -> None:
    """The layer's edges and the noise rate (module docstring)."""
    events = {path: detect_slips(run) for path, run in layer.items()}
    sources = [str(p.relative_to(folder)) for p in layer]
    first = [found[0].onset_stress_ratio for found in events.values() if found]
    ends = [
        e.deflection_min * run.parameters["kappa"] / run.parameters["m"]
        for path, run in layer.items()
        for e in events[path]
        if e.complete
    ]
    for name, values, what in (
        ("layer_yield", first, "the first slide of each packing, loaded from rest"),
        ("layer_slip_end", ends, "the ends of its slips (where the flowing layer froze)"),
    ):
        if len(values) >= 2:
            s = summarize(values)
            out.derived.append(
                CalibratedConstant(
                    name=name,
                    value=s.mean,
                    standard_error=s.sem,
                    fit="layer",
                    reduced_chi2=math.nan,
                    rms=s.std,
                    runs=tuple(sources),
                    note=f"surface |sigma|/m of the layer under gravity at {what}: mean over "
                    f"{s.n}, its standard error; rms: their spread",
                )
            )
    values = {c.name: c.value for c in out.constants}
    if fluid is None or "eps" not in values:
        out.notes.append("noise rate not fitted: it needs the fluid branch and eps")
        return
    try:
        deficit = fits.stuck_surface_deficit(list(layer.values()), list(events.values()))
        fit = fits.fit_noise_rate(
            deficit, **{k: fluid.fit.values[k] for k in FLUID}, eps=values["eps"]
        )
    except FIT_ERRORS as err:
        out.notes.append(f"noise rate not fitted: {reason(err)}")
        return
    eps = next(c for c in out.constants if c.name == "eps")
    rate, rate_se = fit.values["noise_rate"], fit.standard_errors["noise_rate"]
    relative = eps.standard_error / eps.value if math.isfinite(eps.standard_error) else math.nan
    out.derived.append(
        CalibratedConstant(
            name="noise_rate",
            value=rate,
            standard_error=math.hypot(rate_se, rate * relative),
            fit="stuck_deficit",
            reduced_chi2=fit.reduced_chi2,
            rms=fit.rms,
            runs=tuple(sources),
            note=f"the perturbation's rate from the stuck layer's deficit below the plate over "
            f"{deficit.delta.size} bins of delta(0), u = eps R/(2 lambda_s(delta)): the data fix "
            f"eps R = {rate * values['eps']:.3g}; R's error includes eps's"
            + ("" if math.isfinite(relative) else " (eps only bounded: R is a lower bound)"),
        )
    )
    say(f"layer: noise rate {rate:.3g} +- {rate_se:.2g} (eps R = {rate * values['eps']:.3g})")


# ------------------------------------------------------------------ the gate
@dataclass(frozen=True)
class GateRow:
    """One sliding run in the gate: the MD's sigma/m and the model's, with errors, and the
    model's rho(y) against the MD's (rms over the MD's depth bins, chi^2 with the bins'
    errors and how many)."""

    name: str
    m: float
    V0: float
    md: float
    md_sem: float
    model: float
    model_sd: float
    held_out: bool
    rho_rms: float = math.nan
    rho_chi2: float = math.nan
    rho_bins: int = 0


GATED = {"pde": "sliding", "pde-roots": "pde-roots"}
"""The models the gate holds against the MD: each name (as the cross-check's columns call
it) and the registered model whose steady state it is."""


def model_steady_sliding(
    model: str, constants: dict, settings: dict, m: float, V0: float, Ly: float
) -> tuple[float, np.ndarray | None]:
    """A registered model's steady sliding (its ``steady_state``) at plate mass ``m`` and
    speed ``V0`` over a layer ``Ly`` deep: |sigma|/m and rho on its grid from the plate down
    to -Ly (nan and None where it finds none)."""
    entry = registry.get(model)
    try:
        p = ContinuumParameters(**constants, m=m, V0=V0, Ly=Ly)
        with np.errstate(all="ignore"):
            state = entry.steady_state(p, Noise(rate=NOISE_RATE), entry.settings(settings))
    except (SlidingSolveError, ParameterError, FloatingPointError):
        return math.nan, None
    if state is None:
        return math.nan, None
    rho = state.get("rho")
    return float(state["Delta"] * p.kappa / m), None if rho is None else np.asarray(rho)


def model_stress_ratio(
    model: str, constants: dict, settings: dict, m: float, V0: float, Ly: float
) -> float:
    """:func:`model_steady_sliding`'s |sigma|/m."""
    return model_steady_sliding(model, constants, settings, m, V0, Ly)[0]


def rho_in_bins(rho: np.ndarray, Ly: float, centres: np.ndarray, width: float) -> np.ndarray:
    """A model's rho on a uniform grid from the plate (y = 0) to -Ly, averaged over each MD
    depth bin of ``width`` about ``centres`` (the trapezoid mean of its linear interpolant;
    nan for a bin that reaches below the layer)."""
    depth = np.linspace(0.0, Ly, rho.size)
    out = np.full(centres.size, math.nan)
    for k, c in enumerate(centres):
        top, bottom = -c - 0.5 * width, -c + 0.5 * width  # depths below the plate
        if top < -1e-9 * Ly or bottom > Ly * (1 + 1e-9):
            continue
        inner = depth[(depth > top) & (depth < bottom)]
        at = np.concatenate([[top], inner, [bottom]])
        out[k] = float(np.trapezoid(np.interp(at, depth, rho), at) / width)
    return out


def gate_rows(
    model: str, constants: dict, settings: dict, draws: list[dict], profiles, depths
) -> list[GateRow]:
    """Every sliding run against the model at its (m, V0): the model at the constants, its
    spread over ``draws`` of them."""
    rows = []
    for name, prof in profiles.items():
        args = (prof.m, prof.V0, depths[name])
        model_value, rho = model_steady_sliding(model, constants, settings, *args)
        spread = [model_stress_ratio(model, d, settings, *args) for d in draws]
        finite = [x for x in spread if math.isfinite(x)]
        rho_diff = np.full(prof.y.size, math.nan)
        if rho is not None:
            rho_diff = rho_in_bins(rho, depths[name], prof.y, prof.bin_width) - prof.rho
        seen = np.isfinite(rho_diff) & (prof.rho_sem > 0)
        rows.append(
            GateRow(
                name,
                prof.m,
                prof.V0,
                prof.sigma / prof.m,
                prof.sigma_sem / prof.m,
                model_value,
                float(np.std(finite, ddof=1)) if len(finite) > 1 else math.nan,
                name.startswith(GATE),
                rho_rms=float(np.sqrt(np.mean(rho_diff[seen] ** 2))) if seen.any() else math.nan,
                rho_chi2=float(np.sum((rho_diff[seen] / prof.rho_sem[seen]) ** 2)),
                rho_bins=int(seen.sum()),
            )
        )
    return rows


def gate(out: Calibration, model: str, profiles, depths, sources, say) -> Gate:
    """The calibrated continuum's steady sliding (``model``, of :data:`GATED`) against every
    sliding run (module docstring): passed when the rms of sigma/m over all runs and over
    the held-out ones are both at most :data:`GATE_RMS`."""
    constants = {c.name: c.value for c in out.constants}
    entry = registry.get(GATED[model])
    settings = {c.name: c.value for c in out.derived if c.name in entry.option_names}
    names = out.covariance_matrix()
    bounded = {c.name: c.interval_95 for c in out.constants if c.interval_95 is not None}
    draws = draw_constants(constants, names, bounded, GATE_DRAWS, seed=1, accept=valid)
    rows = gate_rows(GATED[model], constants, settings, draws, profiles, depths)
    diff = np.array([r.model - r.md for r in rows])
    err = np.array(
        [math.hypot(r.md_sem, r.model_sd if math.isfinite(r.model_sd) else 0.0) for r in rows]
    )
    held = np.array([r.held_out for r in rows])
    found = np.isfinite(diff)
    # a run at which the model's steady solver finds no state counts against the model
    rms_all = float(np.sqrt(np.mean(diff[found] ** 2))) if found.any() else math.nan
    rms_held = (
        float(np.sqrt(np.mean(diff[held & found] ** 2))) if (held & found).any() else math.nan
    )
    chi2 = float(np.sum((diff[found] / err[found]) ** 2))
    passed = bool(found.all() and rms_all <= GATE_RMS and (not held.any() or rms_held <= GATE_RMS))
    table = "; ".join(
        f"{r.name}: MD {r.md:.4f} +- {r.md_sem:.2g}, model {r.model:.4f} +- {r.model_sd:.2g}"
        for r in rows
    )
    missing = "" if found.all() else f" (no steady state found at {int((~found).sum())} runs)"
    profiled = [r for r in rows if r.rho_bins]
    bins = sum(r.rho_bins for r in profiled)
    rho_rms = (
        math.sqrt(sum(r.rho_rms**2 * r.rho_bins for r in profiled) / bins) if bins else math.nan
    )
    rho_chi2 = sum(r.rho_chi2 for r in profiled)
    paper = [
        model_stress_ratio("sliding", {}, {}, prof.m, prof.V0, depths[name]) - prof.sigma / prof.m
        for name, prof in profiles.items()
    ]
    reference = float(np.sqrt(np.nanmean(np.square(paper))))
    note = (
        f"sigma/m of steady sliding, model - MD: rms {rms_all:.3g} over {int(found.sum())} of "
        f"{len(rows)} runs{missing}, {rms_held:.3g} over the {int(held.sum())} held out; the "
        f"line: every run found and both rms at most {GATE_RMS:g}; rho(y), model - MD in the "
        f"MD's depth bins (reported, not part of the line): rms {rho_rms:.3g}, chi^2 "
        f"{rho_chi2:.3g} over {bins} bins of {len(profiled)} runs; model errors from "
        f"{GATE_DRAWS} draws of the constants; Eq. 2 at the paper's constants, for reference: "
        f"rms {reference:.3g}; {table}"
    )
    parts = note.split("; ")
    say(f"gate of {model} {'passed' if passed else 'FAILED'}: {parts[0]}; {parts[2]}")
    return Gate(
        passed=passed,
        rms=rms_all,
        chi2=chi2,
        dof=len(rows),
        runs=tuple(sources[r.name] for r in rows),
        note=note,
    )


def print_constants(result: Calibration, stream=sys.stdout) -> None:
    """One line per constant: value +- standard error (or its one-sided interval), the fit
    and its reduced chi^2; then what was not fitted, the notes and the gate."""
    stream.write(f"sliding tolerance {result.tolerance:g}\n")
    for c in (*result.constants, *result.derived):
        error = (
            f"in [{c.interval_95[0]:.4g}, {c.interval_95[1]:.4g}] (95 %, on a bound)"
            if c.interval_95 is not None
            else f"+- {c.standard_error:<10.3g}"
        )
        stream.write(
            f"{c.name:<14} {c.value:>12.5g} {error} ({c.fit}, reduced chi2 {c.reduced_chi2:.3g})\n"
        )
    for name, why in result.missing.items():
        stream.write(f"{name:<14} not determined: {why}\n")
    for line in result.notes:
        stream.write(f"{line}\n")
    for model, g in result.gates.items():
        stream.write(f"gate of {model} {'passed' if g.passed else 'FAILED'}: {g.note}\n")
