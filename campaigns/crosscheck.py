"""The cross-check of the theory against our MD: each stick-slip statistic at each scene for
the MD (mean +- standard error over its slips, pooled over seeds), the PDE with the paper's
constants, and the PDE and the reduced model with each set of calibrated constants (labelled:
"calibrated" for ``--params``, further ones by name), each difference to the MD also in
combined standard errors; and the V0 above which each slides steadily. A model that does
not stick-slip at a scene gives no statistics there; its regime is recorded instead.

The MD comes from ensemble folders (:mod:`stickslip.campaigns.ensemble`: ``stickslip md
--seeds``, or an MD scene's folder), one per scene, and from an MD V0 sweep for the sliding
threshold; the continuum models run here, long enough for ``slips`` slips after the first,
their standard errors from their own slips (the noise makes them scatter a little).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from stickslip.analysis import load_run
from stickslip.analysis.ensemble import join_segments, pooled_statistics
from stickslip.analysis.slips import SLIDING_REGIMES, detect_slips
from stickslip.campaigns import registry
from stickslip.campaigns.ensemble import member_runs
from stickslip.campaigns.tradeoff import stick_slip_t_end
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.core.atomic import write_text_atomic
from stickslip.core.keys import content_key
from stickslip.core.paper import NOISE_RATE
from stickslip.core.sweeptable import read_table

OBSERVABLES = {  # the table's name: the per-event statistic
    "period": "period",
    "onset_stress_ratio": "onset_stress_ratio",
    "slip_duration": "slip_duration",
    "deflection_drop": "deflection_drop",
    "deflection_after_slip": "deflection_min",
    "V_m": "v_max",
}
CALIBRATED_MODELS = ("pde", "reduced")
"""The models run with each calibration, as columns "MODEL (LABEL)"."""


@dataclass(frozen=True)
class Estimate:
    """A mean over events with its standard error and the number of events."""

    mean: float
    sem: float
    n: int
    regime: str = ""


def md_estimates(folder: Path) -> dict[str, Estimate]:
    """The MD's pooled statistics from an ensemble folder (every seed's segments joined)."""
    seeds = sorted(int(p.name.removeprefix("seed")) for p in Path(folder).glob("seed*"))
    runs = [join_segments(member_runs(Path(folder), seed)) for seed in seeds]
    runs = [run for run in runs if len(run.series.t)]
    return _estimates(runs)


def _estimates(runs) -> dict[str, Estimate]:
    from stickslip.analysis.slips import slip_statistics

    pooled = pooled_statistics(runs)
    regimes = sorted({slip_statistics(run)["regime"] for run in runs})
    return {
        name: Estimate(pooled[key]["mean"], pooled[key]["sem"], pooled[key]["n"], "/".join(regimes))
        for name, key in OBSERVABLES.items()
    }


MAX_MODEL_T_END = 20000.0
"""The longest continuum run of the table [sqrt(d_p/g)]: a model whose solid holds far past
the MD's onset (calibrated constants can put delta_c far up) gets this long to slip."""


def model_estimates(
    model: str, p: ContinuumParameters, slips: int = 8, max_t_end: float = MAX_MODEL_T_END
) -> dict[str, Estimate]:
    """A continuum model's statistics over ``slips`` slips after the first (from rest, the
    paper's noise).

    The run lasts :func:`stick_slip_t_end` for ``2 slips`` (its period estimate, from the
    paper's constants, runs short at large V0); where that held fewer than ``slips + 1``
    slips it is run again from rest, as long as the first onset and the periods seen say the
    slips need (the first onset again per missing period while no period is seen), up to
    ``max_t_end``.
    """
    entry = registry.get(model)
    t_end = stick_slip_t_end(p, 2 * slips)
    while True:
        run = entry.run(p, Noise(rate=NOISE_RATE), entry.settings(), t_end=t_end)
        events = detect_slips(run)
        if len(events) > slips or t_end >= max_t_end:
            return _estimates([run])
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
    """From an MD V0 sweep (``stickslip sweep --model md``): for each direction the lowest V0
    from which every point of the sweep at or above it slides at ``kappa`` (a sliding regime;
    a short point that slides below one that stick-slips does not count), and the window
    where the up branch still stick-slips while the down branch slides (both coexist); None
    if the sweep has no chain at ``kappa``."""
    rows = [r for r in read_table(Path(sweep_folder) / "sweep.csv") if r["kappa"] == kappa]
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


def column_names(calibrations: Mapping[str, Mapping[str, float]] | None) -> list[str]:
    """The table's columns: the MD, the PDE with the paper's constants, then per calibration
    label each of :data:`CALIBRATED_MODELS`."""
    names = ["md", "pde (paper)"]
    for label in calibrations or {}:
        names += [f"{model} ({label})" for model in CALIBRATED_MODELS]
    return names


def crosscheck(
    md_folders: Mapping[tuple[float, float], Path],
    calibrations: Mapping[str, Mapping[str, float]] | None = None,
    *,
    slips: int = 8,
    max_t_end: float = MAX_MODEL_T_END,
    jobs: int = 1,
    store: Path | None = None,
    say: Callable[[str], None] = lambda text: None,
) -> list[dict]:
    """The table's rows: one per (scene, observable), every column's estimate (with the
    model's regime) and each model's z against the MD. ``calibrations`` maps a label to
    calibrated constants (ContinuumParameters fields), each giving the columns "pde (LABEL)"
    and "reduced (LABEL)"; without it only the paper's PDE is set against the MD. The
    continuum runs (one per scene and column) go ``jobs`` at a time in worker processes;
    the table is the same for any ``jobs``. With a ``store`` folder each run's estimates are
    kept there under a key of everything that determines them (model, physics, settings,
    noise, ``slips``, ``max_t_end``) and reused when asked again."""
    columns = {scene: {"md": md_estimates(folder)} for scene, folder in md_folders.items()}
    runs = {}  # (scene, column): (model, parameters)
    for V0, kappa in md_folders:
        paper = ContinuumParameters(V0=V0, kappa=kappa)
        runs[(V0, kappa), "pde (paper)"] = ("pde", paper)
        for label, constants in (calibrations or {}).items():
            for model in CALIBRATED_MODELS:
                runs[(V0, kappa), f"{model} ({label})"] = (model, paper.replace(**constants))
    found = _model_runs(runs, slips, max_t_end, jobs, store, say)
    for (scene, column), estimates in found.items():
        columns[scene][column] = estimates
    rows = []
    for (V0, kappa), scene_columns in columns.items():
        order = ["md"] + [column for (scene, column) in runs if scene == (V0, kappa)]
        for name in OBSERVABLES:
            md = scene_columns["md"][name]
            row = {"V0": V0, "kappa": kappa, "observable": name}
            for column in order:
                e = scene_columns[column][name]
                row[column] = {"mean": e.mean, "sem": e.sem, "n": e.n, "regime": e.regime}
                if column != "md":
                    row[column]["z"] = z_score(e, md)
            rows.append(row)
    return rows


def _model_runs(runs: dict, slips: int, max_t_end: float, jobs: int, store, say) -> dict:
    """:func:`model_estimates` of every (scene, column): (model, parameters), ``jobs`` at a
    time, each shown as it finishes; those kept in ``store`` are read instead."""
    paths = {key: _stored_path(store, *run, slips, max_t_end) for key, run in runs.items()}
    done = {key: _read_estimates(path) for key, path in paths.items() if path and path.exists()}
    for key in done:
        say(f"V0 = {key[0][0]:g}, kappa = {key[0][1]:g}: {key[1]} read from {paths[key]}")

    def finished(key, estimates):
        if paths[key]:
            _write_estimates(paths[key], estimates)
        (V0, kappa), column = key
        say(f"V0 = {V0:g}, kappa = {kappa:g}: {column} done")
        done[key] = estimates

    todo = {key: run for key, run in runs.items() if key not in done}
    if jobs <= 1:
        for key, run in todo.items():
            finished(key, model_estimates(*run, slips, max_t_end))
    elif todo:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {
                pool.submit(model_estimates, *run, slips, max_t_end): key
                for key, run in todo.items()
            }
            for future in as_completed(futures):
                finished(futures[future], future.result())
    return {key: done[key] for key in runs}


def _stored_path(store, model: str, p: ContinuumParameters, slips: int, max_t_end: float):
    if store is None:
        return None
    determined_by = {
        "model": model,
        "physics": p.as_dict(),
        "settings": registry.get(model).settings(),
        "noise_rate": NOISE_RATE,
        "slips": slips,
        "max_t_end": max_t_end,
    }
    return Path(store) / f"{model}-{content_key(determined_by)}.json"


def _write_estimates(path: Path, estimates: dict[str, Estimate]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps({n: asdict(e) for n, e in estimates.items()}, indent=1))


def _read_estimates(path: Path) -> dict[str, Estimate]:
    return {n: Estimate(**e) for n, e in json.loads(path.read_text()).items()}


def model_sliding_threshold(model: str, p: ContinuumParameters) -> float:
    """The V0 above which a continuum model slides steadily: for the PDE the linear
    stability threshold of its steady sliding (:func:`stickslip.continuum.sliding.
    stability_threshold`), for the reduced model the lowest V0 of a log-spaced scan (24
    points in [0.01, 1], each from rest) at which it slides; nan if neither end of the
    range decides."""
    from stickslip.analysis.slips import slip_statistics
    from stickslip.campaigns.sweep import point_duration
    from stickslip.continuum.sliding import SlidingSolveError, stability_threshold

    if model == "pde":
        try:
            with np.errstate(all="ignore"):  # a failing Newton iteration says so itself
                return stability_threshold(p)
        except (ValueError, SlidingSolveError):  # no sign change, or no steady state found
            return math.nan
    entry = registry.get(model)
    for V0 in np.geomspace(0.01, 1.0, 24):
        q = p.replace(V0=float(V0))
        run = entry.run(q, Noise(rate=NOISE_RATE), entry.settings(), t_end=point_duration(q))
        if slip_statistics(run)["regime"] in SLIDING_REGIMES:
            return float(V0)
    return math.nan


def thresholds(
    sweep_folder: Path | None,
    calibrations: Mapping[str, Mapping[str, float]] | None,
    kappa: float = 2.7,
) -> dict:
    """The sliding thresholds of every column (:func:`column_names`) at ``kappa``."""
    paper = ContinuumParameters(kappa=kappa)
    out = {"md": md_sliding_threshold(sweep_folder, kappa) if sweep_folder else None}
    out["pde (paper)"] = model_sliding_threshold("pde", paper)
    for label, constants in (calibrations or {}).items():
        p = paper.replace(**constants)
        for model in CALIBRATED_MODELS:
            out[f"{model} ({label})"] = model_sliding_threshold(model, p)
    return out


def source_runs(md_folders: Mapping[tuple[float, float], Path]) -> list[str]:
    """The MD run files behind the table (for its provenance)."""
    return sorted(str(p) for f in md_folders.values() for p in Path(f).glob("seed*/segment*.h5"))


def md_parameters_of(folder: Path) -> dict:
    """The MD parameters of an ensemble folder's first segment (grains, dt, kn, ...)."""
    first = next(iter(sorted(Path(folder).glob("seed*/segment000.h5"))))
    return load_run(first).parameters
