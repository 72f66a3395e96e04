"""The cross-check of the theory against our MD: each stick-slip statistic at each scene for
the MD (mean +- standard error over its slips, pooled over seeds), the paper's models (the
registry's ``paper_model``) with the paper's constants, and each continuum model of
``models`` with each set of calibrated constants it can run with (labelled: "calibrated" for
``--params``, further ones by name), each difference to the MD also in
combined standard errors, and one joint test per scene and column over all the statistics
(:mod:`stickslip.analysis.joint`: the MD's covariance of the statistics over its slips); and
the V0 above which each slides steadily. A model that does not stick-slip at a scene gives no
statistics there; its regime is recorded instead.

A model column is ``draws`` continuum runs, each with its own noise seed and, for a
calibration with a covariance (a calibration file of version 2), its own draw of the
constants from it (:func:`stickslip.core.calibration_file.draw_constants`): the column's
value is the mean over the draws, its error their standard deviation (the prediction's
spread from the constants' uncertainty and the noise), and the joint test takes their
covariance. With ``draws = 0`` each column is one run at the constants (its error the spread
of its own slips' mean).

The MD comes from ensemble folders (:mod:`stickslip.campaigns.ensemble`: ``stickslip md
--seeds``, or an MD scene's folder), one per scene, and from an MD V0 sweep for the sliding
threshold; the continuum models run here, long enough for ``slips`` slips after the first.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from stickslip.analysis import load_run
from stickslip.analysis.ensemble import join_segments, pooled_statistics
from stickslip.analysis.joint import joint_test, slip_vectors
from stickslip.analysis.observables import CROSSCHECK, get
from stickslip.analysis.slips import SLIDING_REGIMES, detect_slips
from stickslip.campaigns import registry
from stickslip.campaigns.backend import as_finished
from stickslip.campaigns.ensemble import member_runs
from stickslip.campaigns.tradeoff import stick_slip_t_end
from stickslip.continuum.parameters import ContinuumParameters, Noise, valid
from stickslip.continuum.stepping import StepFailure
from stickslip.core.atomic import write_text_atomic
from stickslip.core.calibration_file import Calibration, draw_constants
from stickslip.core.keys import content_key
from stickslip.core.paper import NOISE_RATE
from stickslip.core.sweeptable import read_table
from stickslip.core.validation import ParameterError

OBSERVABLES = CROSSCHECK
"""The statistics of the table, in its order (:mod:`stickslip.analysis.observables`)."""
CALIBRATED_MODELS = ("pde", "reduced", "pde-roots", "pde-saddle-node")
"""The models run with each calibration, as columns "MODEL (LABEL)"; a model whose settings
a calibration holds (the roots variant's fluid branch and edges, derived quantities of the
file) runs with them, drawn from their errors with the constants; one whose settings it does
not hold (other than those of :data:`EQ2_MODELS`) has no column."""
EQ2_MODELS = tuple(n for n in registry.names() if registry.get(n).eq2_constants)
"""The models whose constants are Eq. 2's (the registry's ``eq2_constants``), which every
calibration runs: Eqs. 1-6, their reduction (Eq. 9) and the footnote's saddle-node variant."""
PAPER_MODELS = tuple(n for n in registry.names() if registry.get(n).paper_model)
"""The models also run at the paper's constants, as columns "MODEL (paper)" (the
registry's ``paper_model``): Eqs. 1-6 and the footnote's variant of them."""
CONSTANTS_GATE = "pde"
"""The model whose gate is the constants' own (steady sliding of Eqs. 1-6): a column whose
model has no gate of its own is labelled by it."""
DRAWS = 30
"""Continuum runs per model column (constants and noise seed drawn for each)."""


@dataclass(frozen=True)
class Estimate:
    """A mean over events with its standard error and the number of events."""

    mean: float
    sem: float
    n: int
    regime: str = ""


def md_runs(folder: Path) -> list:
    """The runs of an ensemble folder, every seed's segments joined."""
    seeds = sorted(int(p.name.removeprefix("seed")) for p in Path(folder).glob("seed*"))
    runs = [join_segments(member_runs(Path(folder), seed)) for seed in seeds]
    return [run for run in runs if len(run.series.t)]


def md_estimates(folder: Path) -> dict[str, Estimate]:
    """The MD's pooled statistics from an ensemble folder (every seed's segments joined)."""
    return _estimates(md_runs(folder))


def _estimates(runs, observables: Sequence[str] = OBSERVABLES) -> dict[str, Estimate]:
    from stickslip.analysis.slips import slip_statistics

    pooled = pooled_statistics(runs)
    regimes = sorted({slip_statistics(run)["regime"] for run in runs})
    return {
        name: Estimate(
            pooled[get(name).key]["mean"],
            pooled[get(name).key]["sem"],
            pooled[get(name).key]["n"],
            "/".join(regimes),
        )
        for name in observables
    }


def drawn_estimates(found: list[dict[str, Estimate]]) -> dict[str, Estimate]:
    """One column from its draws' estimates: per statistic the mean over the draws that give
    it and their standard deviation (the prediction's spread); the regimes seen."""
    regimes = "/".join(sorted({e.regime for f in found for e in f.values() if e.regime}))
    out = {}
    for name in OBSERVABLES:
        means = np.array([f[name].mean for f in found if math.isfinite(f[name].mean)])
        sd = float(np.std(means, ddof=1)) if means.size > 1 else math.nan
        out[name] = Estimate(
            float(means.mean()) if means.size else math.nan, sd, means.size, regimes
        )
    return out


MAX_MODEL_T_END = 20000.0
"""The longest continuum run of the table [sqrt(d_p/g)]: a model whose solid holds far past
the MD's onset (calibrated constants can put delta_c far up) gets this long to slip."""


def model_estimates(
    model: str,
    p: ContinuumParameters,
    slips: int = 8,
    max_t_end: float = MAX_MODEL_T_END,
    seed: int = 0,
    settings: dict | None = None,
    noise_rate: float = NOISE_RATE,
    observables: Sequence[str] = OBSERVABLES,
) -> dict[str, Estimate]:
    """A continuum model's ``observables`` over ``slips`` slips after the first (from rest,
    the noise at ``noise_rate`` drawn with ``seed``; the model's ``settings`` over its
    defaults).

    The run lasts :func:`stick_slip_t_end` for ``2 slips`` (its period estimate, from the
    paper's constants, runs short at large V0); where that held fewer than ``slips + 1``
    slips it is run again from rest, as long as the first onset and the periods seen say the
    slips need (the first onset again per missing period while no period is seen), up to
    ``max_t_end``.
    """
    entry = registry.get(model)
    t_end = stick_slip_t_end(p, 2 * slips)
    while True:
        try:
            run = entry.run(
                p, Noise(rate=noise_rate), entry.settings(settings), t_end=t_end, seed=seed
            )
        except ParameterError as err:  # a draw the model refuses: its regime says why
            why = "refused: " + "; ".join(err.problems)
            return {name: Estimate(math.nan, math.nan, 0, why) for name in observables}
        except StepFailure as err:  # a draw the solver cannot integrate: the same
            why = f"failed: {err}"
            return {name: Estimate(math.nan, math.nan, 0, why) for name in observables}
        events = detect_slips(run)
        if len(events) > slips or t_end >= max_t_end:
            return _estimates([run], observables)
        first = events[0].onset if events else t_end
        onsets = [e.onset for e in events]
        period = (onsets[-1] - onsets[0]) / (len(onsets) - 1) if len(onsets) > 1 else first
        t_end = min(max(1.1 * (first + slips * period), 2.0 * run.series.t[-1]), max_t_end)


def z_score(model: Estimate, md: Estimate) -> float:
    """(model - MD) in combined standard errors (the model's own error counted where
    finite)."""
    model_sem = model.sem if math.isfinite(model.sem) else 0.0
    combined = math.hypot(md.sem, model_sem)
    if not (math.isfinite(combined) and combined > 0):
        return math.nan
    return (model.mean - md.mean) / combined


def md_sliding_threshold(sweep_folder: Path, kappa: float = 2.7) -> dict | None:
    """:func:`sweep_sliding_threshold` of an MD V0 sweep's table (``stickslip sweep --model
    md``, ``sweep_folder/sweep.csv``)."""
    return sweep_sliding_threshold(read_table(Path(sweep_folder) / "sweep.csv"), kappa)


def sweep_sliding_threshold(rows: Sequence[dict], kappa: float = 2.7) -> dict | None:
    """From the rows of V0 sweeps (any model's): for each direction the lowest V0 from which
    every point at or above it slides at ``kappa`` (a sliding regime; a short point that
    slides below one that stick-slips does not count; nan where the highest point does not
    slide), and the window where the up branch still stick-slips while the down branch
    slides (both coexist); None if the rows have no chain at ``kappa``."""
    rows = [r for r in rows if r["kappa"] == kappa]
    if not rows:
        return None
    out = {}
    for direction in ("up", "down"):
        mine = sorted((r for r in rows if r["direction"] == direction), key=lambda r: -r["V0"])
        out[direction] = math.nan
        for r in mine:  # from the top down, while it slides
            if r["regime"] not in SLIDING_REGIMES:
                break
            out[direction] = r["V0"]
    out["coexistence"] = (out["down"], out["up"]) if out["down"] < out["up"] else None
    return out


def column_names(
    calibrations: Mapping | None, models: Sequence[str] = CALIBRATED_MODELS
) -> list[str]:
    """The table's columns: the MD, each of ``models`` in :data:`PAPER_MODELS` with the
    paper's constants, then per calibration label each of ``models`` it runs."""
    names = ["md", *(f"{model} (paper)" for model in paper_models(models))]
    for label, calibration in (calibrations or {}).items():
        names += [
            column_label(model, label, calibration)
            for model in models
            if model in EQ2_MODELS or settings_draws(calibration, model, 0) is not None
        ]
    return names


def paper_models(models: Sequence[str]) -> list[str]:
    """Those of ``models`` run at the paper's constants (:data:`PAPER_MODELS`)."""
    return [model for model in models if model in PAPER_MODELS]


def column_label(model: str, label: str, calibration) -> str:
    """ "MODEL (LABEL)", with ", gate failed" where the calibration's gate of that model
    failed, or for a model without a gate of its own the constants' gate
    (:data:`CONSTANTS_GATE`): every table that shows the column says so."""
    gates = calibration.gates if isinstance(calibration, Calibration) else {}
    gate = gates.get(model, gates.get(CONSTANTS_GATE))
    failed = gate is not None and not gate.passed
    return f"{model} ({label}{', gate failed' if failed else ''})"


def constants_of(calibration: Calibration | Mapping[str, float]) -> dict[str, float]:
    """The constants of a calibration (a file's, or a plain mapping of them)."""
    if isinstance(calibration, Calibration):
        return {name: c.value for name, c in calibration.constants.items()}
    return dict(calibration)


def constant_draws(calibration: Calibration | Mapping[str, float], n: int) -> list[dict]:
    """``n`` sets of constants: drawn from the calibration's covariance (and its one-sided
    intervals) where it has one, else ``n`` times its values; ``[values]`` for ``n = 0``."""
    values = constants_of(calibration)
    if n == 0:
        return [values]
    if not isinstance(calibration, Calibration) or calibration.covariance is None:
        return [values] * n
    bounded = {name: c.interval_95 for name, c in calibration.constants.items() if c.interval_95}
    covariance = (calibration.covariance_names, calibration.covariance)
    return draw_constants(values, covariance, bounded, n, seed=1, accept=valid)


def settings_draws(calibration, model: str, n: int) -> list[dict] | None:
    """The model's settings that the calibration holds (derived quantities named as its
    options), ``n`` times drawn from their errors, independently (their values for ``n =
    0``); None where it holds none of them, or for a plain mapping of constants."""
    if not isinstance(calibration, Calibration):
        return None
    options = registry.get(model).option_names
    held = {name: c for name, c in calibration.derived.items() if name in options}
    if not held:
        return None
    if n == 0:
        return [{name: c.value for name, c in held.items()}]
    rng = np.random.default_rng(2)
    return [
        {name: float(rng.normal(c.value, c.standard_error)) for name, c in held.items()}
        for _ in range(n)
    ]


def noise_draws(calibration, n: int, fitted: bool = False) -> list[float]:
    """The noise rate of each of ``n`` draws (one for ``n = 0``): with ``fitted``, the
    calibration's ``noise_rate`` (a derived quantity of the file) drawn log-normally from its
    relative error; else, or where it holds none, the paper's rate."""
    held = calibration.derived.get("noise_rate") if isinstance(calibration, Calibration) else None
    if held is None or not fitted:
        return [NOISE_RATE] * max(n, 1)
    if n == 0:
        return [held.value]
    spread = held.standard_error / held.value if math.isfinite(held.standard_error) else 0.0
    rng = np.random.default_rng(3)
    return [float(held.value * math.exp(rng.normal(0.0, spread))) for _ in range(n)]


def crosscheck(
    md_folders: Mapping[tuple[float, float], Path],
    calibrations: Mapping[str, Calibration | Mapping[str, float]] | None = None,
    *,
    models: Sequence[str] = CALIBRATED_MODELS,
    slips: int = 8,
    draws: int = 0,
    fitted_noise: bool = False,
    max_t_end: float = MAX_MODEL_T_END,
    jobs: int = 1,
    store: Path | None = None,
    say: Callable[[str], None] = lambda text: None,
) -> tuple[list[dict], list[dict]]:
    """The table's rows, one per (scene, observable), every column's estimate (with the model's
    regime) and each model's z against the MD; and the joint tests, one per scene and model
    column (:func:`stickslip.analysis.joint.joint_test`). ``calibrations`` maps a label to a
    calibration (a file's, with its covariance, or a plain mapping of constants), each
    giving a column "MODEL (LABEL)" for each of ``models`` it runs (:func:`column_names`);
    without it only the paper's constants are set against the MD. Each model column is
    ``draws`` runs (module docstring; 0: one run at the constants), at the paper's noise
    rate, or with ``fitted_noise`` at each calibration's fitted one (:func:`noise_draws`).
    The continuum runs go ``jobs`` at a time in worker processes; the table is the same for
    any ``jobs``. With a ``store`` folder each run's estimates are kept there under a key of
    everything that determines them (model, physics, settings, noise and its seed,
    ``slips``, ``max_t_end``) and reused when asked again."""
    scenes_md = {scene: md_runs(folder) for scene, folder in md_folders.items()}
    columns = {scene: {"md": _estimates(runs)} for scene, runs in scenes_md.items()}
    sets = {"paper": [{}] * max(draws, 1)}
    sets.update({label: constant_draws(c, draws) for label, c in (calibrations or {}).items()})
    runs = {}  # (scene, column, draw): (model, parameters, seed, settings)
    order = {}
    for V0, kappa in md_folders:
        paper = ContinuumParameters(V0=V0, kappa=kappa)
        order[V0, kappa] = [f"{model} (paper)" for model in paper_models(models)]
        for model in paper_models(models):
            for k, constants in enumerate(sets["paper"]):
                runs[(V0, kappa), f"{model} (paper)", k] = (
                    model,
                    paper.replace(**constants),
                    k,
                    None,
                    NOISE_RATE,
                )
        for label, calibration in (calibrations or {}).items():
            for model in models:
                settings = settings_draws(calibration, model, draws)
                if model not in EQ2_MODELS and settings is None:
                    continue
                column = column_label(model, label, calibration)
                order[V0, kappa].append(column)
                rates = noise_draws(calibration, draws, fitted_noise)
                for k, constants in enumerate(sets[label]):
                    own = None if settings is None else settings[k]
                    p = paper.replace(**constants)
                    runs[(V0, kappa), column, k] = (model, p, k, own, rates[k])
    found = model_runs(runs, slips, max_t_end, jobs, store, say)
    per_column = {}
    for (scene, column, _), estimates in found.items():
        per_column.setdefault((scene, column), []).append(estimates)
    for (scene, column), estimates in per_column.items():
        columns[scene][column] = estimates[0] if draws == 0 else drawn_estimates(estimates)
    rows, joint = [], []
    for (V0, kappa), scene_columns in columns.items():
        for name in OBSERVABLES:
            md = scene_columns["md"][name]
            row = {"V0": V0, "kappa": kappa, "observable": name}
            for column in ["md", *order[V0, kappa]]:
                e = scene_columns[column][name]
                row[column] = {"mean": e.mean, "sem": e.sem, "n": e.n, "regime": e.regime}
                if column != "md":
                    row[column]["z"] = z_score(e, md)
            rows.append(row)
        vectors = slip_vectors(scenes_md[V0, kappa])
        for column in order[V0, kappa]:
            drawn = per_column[(V0, kappa), column]
            means = np.array([[d[n].mean for n in OBSERVABLES] for d in drawn])
            if draws == 0:
                cov = np.diag([scene_columns[column][n].sem ** 2 for n in OBSERVABLES])
            else:
                finite = means[np.all(np.isfinite(means), axis=1)]
                cov = (
                    np.cov(finite, rowvar=False)
                    if len(finite) > 1
                    else np.full((len(OBSERVABLES),) * 2, math.nan)
                )
            mean = np.array([scene_columns[column][n].mean for n in OBSERVABLES])
            test = joint_test(vectors, mean, cov, OBSERVABLES)
            joint.append({"V0": V0, "kappa": kappa, "column": column, **test.as_dict()})
    return rows, joint


def model_runs(
    runs: dict,
    slips: int,
    max_t_end: float,
    jobs: int,
    store: Path | None,
    say: Callable[[str], None],
    observables: Sequence[str] = OBSERVABLES,
) -> dict:
    """:func:`model_estimates` of ``observables`` for every (scene, column, draw): (model,
    parameters, seed, settings, noise rate), ``jobs`` at a time, each column shown as its
    last draw finishes; those kept in ``store`` are read instead, and new ones kept there."""
    paths = {
        key: _stored_path(store, *run, slips, max_t_end, observables) for key, run in runs.items()
    }
    done = {key: _read_estimates(path) for key, path in paths.items() if path and path.exists()}
    if done:
        say(f"{len(done)} of {len(runs)} continuum runs read from {store}")
    left = {}
    for key in runs:
        left[key[:2]] = left.get(key[:2], 0) + (key not in done)

    def finished(key, estimates):
        if paths[key]:
            _write_estimates(paths[key], estimates)
        done[key] = estimates
        left[key[:2]] -= 1
        if left[key[:2]] == 0:
            (V0, kappa), column = key[:2]
            say(f"V0 = {V0:g}, kappa = {kappa:g}: {column} done")

    todo = [key for key in runs if key not in done]
    work = [
        (model, p, slips, max_t_end, seed, settings, rate, observables)
        for model, p, seed, settings, rate in (runs[key] for key in todo)
    ]
    for i, future in as_finished(model_estimates, work, jobs=max(jobs, 1)):
        finished(todo[i], future.result())
    return {key: done[key] for key in runs}


def _stored_path(
    store,
    model: str,
    p: ContinuumParameters,
    seed: int,
    settings: dict | None,
    noise_rate: float,
    slips: int,
    max_t_end: float,
    observables: Sequence[str] = OBSERVABLES,
):
    if store is None:
        return None
    determined_by = {
        "model": model,
        "physics": p.as_dict(),
        "settings": registry.get(model).settings(settings),
        "noise_rate": noise_rate,
        "slips": slips,
        "max_t_end": max_t_end,
    }
    if seed:  # the first seed's key is the one before seeds were drawn
        determined_by["seed"] = seed
    if tuple(observables) != tuple(OBSERVABLES):  # the table's own keys stay as they were
        determined_by["observables"] = list(observables)
    return Path(store) / f"{model}-{content_key(determined_by)}.json"


def _write_estimates(path: Path, estimates: dict[str, Estimate]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps({n: asdict(e) for n, e in estimates.items()}, indent=1))


def _read_estimates(path: Path) -> dict[str, Estimate]:
    return {n: Estimate(**e) for n, e in json.loads(path.read_text()).items()}


def model_sliding_threshold(
    model: str, p: ContinuumParameters, settings: dict | None = None
) -> float:
    """The V0 above which a continuum model slides steadily: the model's own threshold where
    the registry has one (the linear stability of its steady sliding), else the lowest V0 of
    a log-spaced scan (24 points in [0.01, 1], each from rest) at which it slides; nan if
    neither end of the range decides."""
    from stickslip.analysis.slips import slip_statistics
    from stickslip.campaigns.sweep import point_duration
    from stickslip.continuum.sliding import SlidingSolveError

    entry = registry.get(model)
    if entry.sliding_threshold is not None:
        try:
            with np.errstate(all="ignore"):  # a failing Newton iteration says so itself
                return entry.sliding_threshold(p, entry.settings(settings))
        except (ValueError, SlidingSolveError):  # no sign change, or no steady state found
            return math.nan
    for V0 in np.geomspace(0.01, 1.0, 24):
        q = p.replace(V0=float(V0))
        run = entry.run(
            q, Noise(rate=NOISE_RATE), entry.settings(settings), t_end=point_duration(q)
        )
        if slip_statistics(run)["regime"] in SLIDING_REGIMES:
            return float(V0)
    return math.nan


def thresholds(
    sweep_folder: Path | None,
    calibrations: Mapping[str, Calibration | Mapping[str, float]] | None,
    kappa: float = 2.7,
    models: Sequence[str] = CALIBRATED_MODELS,
) -> dict:
    """The sliding thresholds of every column (:func:`column_names`) at ``kappa``, at the
    calibrations' constants."""
    paper = ContinuumParameters(kappa=kappa)
    out = {"md": md_sliding_threshold(sweep_folder, kappa) if sweep_folder else None}
    for model in paper_models(models):
        out[f"{model} (paper)"] = model_sliding_threshold(model, paper)
    for label, calibration in (calibrations or {}).items():
        p = paper.replace(**constants_of(calibration))
        for model in models:
            settings = settings_draws(calibration, model, 0)
            if model in EQ2_MODELS or settings is not None:
                own = None if settings is None else settings[0]
                out[column_label(model, label, calibration)] = model_sliding_threshold(
                    model, p, own
                )
    return out


def source_runs(md_folders: Mapping[tuple[float, float], Path]) -> list[str]:
    """The MD run files behind the table (for its provenance)."""
    return sorted(str(p) for f in md_folders.values() for p in Path(f).glob("seed*/segment*.h5"))


def md_parameters_of(folder: Path) -> dict:
    """The MD parameters of an ensemble folder's first segment (grains, dt, kn, ...)."""
    first = next(iter(sorted(Path(folder).glob("seed*/segment000.h5"))))
    return load_run(first).parameters
