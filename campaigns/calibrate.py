"""The calibration campaign (``stickslip calibrate``): the MD runs of the calibration scenes
(:mod:`stickslip.orchestrate.calibration`) side by side; their fits into a calibration file
are :mod:`stickslip.campaigns.calibration_fit`'s.

The runs (:func:`default_runs`):

* ``uniform-seed{S}-T{T}``: the stress cell, 400 grains under Lx = 30 (a layer ~13 d_p deep)
  between two grain walls without gravity, the normal load P = 20 (the stick-slip plate's
  m), delta stepped 0.1 -> 0.40 -> 0.15 in 27 steps of T = 15 or 30 time units, on the
  packings S = 1, 2, 3 (:data:`CELL_SEEDS`, :data:`CELL_DWELLS`): rho_*, delta_*, A and the
  edges of bistability from the steady states, eps from the relaxation after the steps
  between two fluid states;
* ``sliding-m{m}-V{V0}``: the plate at controlled speed V0 = 0.1, 0.3, 1 over 600 grains
  under Lx = 30 (~20 d_p), masses m = 10, 20, 40, 40 time units each: mu_f, q from the
  depth profiles of all nine, D from each one's rho(y);
* ``gate-m{m}-V{V0}``: three more (:data:`GATE_PAIRS`) that no fit uses, for the gate.

Each run is a file ``DIR/runs/{kind}-{KEY}.h5``, KEY a hash of what determines it
(:func:`stickslip.orchestrate.calibration.scene_key`: the scene, its packing's key, its deck
template), recorded with its scene in ``DIR/campaign.json``; a complete one is read, never
run again (a recorded one is found without computing its key, so without LAMMPS), so a
campaign started again in the same folder runs only what is missing (an interrupted run
starts over: calibration runs keep no checkpoints, they last minutes). Every run is a
process of its own (a calibration scene job; LAMMPS's contact history); the packings they
need are prepared first, one task each. Both kinds of task run through the campaigns'
backend (:mod:`stickslip.campaigns.backend`: a local process pool, default one per core, or
a Dask cluster whose workers see DIR and the packing cache at the same paths), with a line
on standard error as each run ends. :data:`COST_PER_GRAIN_TIME` sizes a campaign
(:func:`estimated_cost`); the committed campaign's costs and results are in
data/calibration/README.md and docs/results.md.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from stickslip.campaigns.backend import as_finished, check_backend
from stickslip.core.atomic import write_text_atomic
from stickslip.core.runformat import RunFileError, read_run, remove_temporaries
from stickslip.core.validation import raise_problems
from stickslip.orchestrate.calibration import (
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
"""Wall time per grain and time unit of a calibration scene [s], what :func:`estimated_cost`
sizes a campaign by: the median of a first campaign's ten runs, two side by side on a
2-core machine; the committed campaign's cells ran at 2.0e-3 to 3.6e-3 (data/calibration)."""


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

    Backends as every campaign's (:mod:`stickslip.campaigns.backend`): a process pool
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
    backend = {"jobs": jobs, "scheduler": scheduler, "workers": workers}
    keys = list(packings)
    work = [(json.dumps(asdict(packings[key][0].scene.md)), cache) for key in keys]
    for done, (i, future) in enumerate(as_finished(_prepare, work, **backend), 1):
        failure, elapsed = future.result(), time.perf_counter() - start
        state = f"failed: {failure}" if failure else "ready"
        say(f"packing {keys[i]} {state} ({done}/{len(work)}), {elapsed:.0f} s")
        if failure:
            for r in packings[keys[i]]:
                result.failed[r.name] = f"its packing failed: {failure}"
    todo = [r for r in todo if r.name not in result.failed]
    say(f"{len(todo)} runs, about {estimated_cost(todo):.0f} s of work (one after the other)")
    work = [(r.scene, str(result.paths[r.name]), cache) for r in todo]
    for done, (i, future) in enumerate(as_finished(run_in_process, work, **backend), 1):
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
