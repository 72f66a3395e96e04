"""V0 sweeps with continuation, parallel chains and resume (``stickslip sweep``).

A sweep is a set of *chains*: for each kappa and each direction ("up": increasing V0, "down":
decreasing), the points are run in order and each starts from the final state of the one
before, so that a coexistence window shows as two branches. The first point of an up chain
starts from rest (stuck, spring unloaded); the first of a down chain starts from steady
sliding where the model has such a state (else from rest). Chains are independent and run
in parallel through the campaigns' backend (:func:`stickslip.campaigns.backend.run_chains`):
by default over the machine's cores in a process pool, each point shown as it finishes, or
as tasks on a Dask cluster (:mod:`stickslip.campaigns.sweep_dask`, ``--scheduler``).

Every point is keyed by a hash of what determines it (model, physics, noise, run length,
numerics, and the key of the point it continues from) and written to ``DIR/points/KEY.h5``
(the common run format, atomically). A sweep started again in the same folder reuses every
finished point and runs only the rest: an interrupted sweep loses at most the points that
were running. The results are gathered into ``DIR/sweep.csv`` (one row per point), written
by the calling process only.

Any registered model with a time run can be swept (:mod:`stickslip.campaigns.registry`);
``settings`` holds its settings. Models that run in a process of their own (MD: LAMMPS keeps
the granular contact history of one run per process) continue from the point before through
its run file: a chain's first point from the prepared packing (both directions: MD has no
steady-sliding state to start a down chain from, so its first, fastest point starts from
rest and slides), each later one with ``--from-state``, from the checkpoint the point
before it ended on (its restart file beside its run file), the spring's deflection carried
over. For MD ``settings`` are further ``stickslip md`` parameters (grains, Lx, preload, seed,
kn, ...; MDParameters fields) and ``cache`` the packing cache.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from stickslip.analysis import load_run
from stickslip.analysis.observables import get
from stickslip.analysis.slips import slip_statistics
from stickslip.campaigns import registry
from stickslip.campaigns.backend import run_chains
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.core.keys import content_key
from stickslip.core.paper import NOISE_RATE
from stickslip.core.runformat import RunFileError, remove_temporaries, write_run
from stickslip.core.sweeptable import COLUMNS, write_table
from stickslip.core.validation import (
    ParameterError,
    in_range,
    non_negative,
    one_of,
    positive,
    raise_problems,
)

DIRECTIONS = ("up", "down", "both")


def parse_range(text: str, log: bool = False) -> np.ndarray:
    """``START:STOP:N`` as N values from START to STOP (geometric if ``log``)."""
    try:
        start, stop, n = text.split(":")
        start, stop, n = float(start), float(stop), int(n)
    except ValueError:
        raise ParameterError([f"V0 = {text!r} is not START:STOP:N"]) from None
    raise_problems(
        [positive("V0 start", start), positive("V0 stop", stop), in_range("V0 count", n, 1, 10_000)]
    )
    return np.geomspace(start, stop, n) if log else np.linspace(start, stop, n)


def point_duration(p: ContinuumParameters, cycles: int = 3) -> float:
    """Run length of one point: the first loading from rest and ``cycles`` slip cycles.

    Loading to the onset takes about 0.4 m/(kappa V0); a cycle at most 0.2 m/(kappa V0) of
    loading and two spring periods of slip.
    """
    load = p.m / (p.kappa * p.V0)
    return 0.4 * load + cycles * (0.2 * load + 4 * math.pi / p.omega)


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs. ``physics`` holds the ContinuumParameters fields except V0 and
    kappa; ``settings`` the model's settings (:meth:`registry.Model.settings`); ``t_point``
    None means :func:`point_duration`, at least ``t_min`` (near the loss of stability of
    sliding, oscillations decay over hundreds of time units)."""

    model: str
    V0: tuple[float, ...]
    kappas: tuple[float, ...]
    direction: str = "both"
    noise_rate: float = NOISE_RATE
    physics: dict = field(default_factory=dict)
    t_point: float | None = None
    cycles: int = 3
    t_min: float = 0.0
    settings: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        raise_problems(
            [
                one_of("model", self.model, registry.names(time_run=True)),
                one_of("direction", self.direction, DIRECTIONS),
                in_range("cycles", self.cycles, 1, 1000),
                None if self.t_point is None else positive("t_point", self.t_point),
                non_negative("t_min", self.t_min),
                *(positive("kappa", k) for k in self.kappas),
            ]
        )
        settings = self.model_settings()
        for V0, kappa in ((self.V0[0], self.kappas[0]), (self.V0[-1], self.kappas[-1])):
            p = self.parameters(V0, kappa)  # validates the physics before any work
            if self.model_entry.parameters is not ContinuumParameters:
                registry.md_parameters(p, settings, 1.0)
        Noise(rate=self.noise_rate)

    @property
    def model_entry(self) -> registry.Model:
        return registry.get(self.model)

    def model_settings(self) -> dict:
        """The model's settings: those given, over its defaults (refused if unknown)."""
        return self.model_entry.settings(self.settings)

    def parameters(self, V0: float, kappa: float) -> ContinuumParameters:
        return ContinuumParameters(**{**self.physics, "V0": float(V0), "kappa": float(kappa)})

    def chains(self) -> list[tuple[float, str, list[float]]]:
        """(kappa, direction, V0 values in order) for every chain."""
        directions = ("up", "down") if self.direction == "both" else (self.direction,)
        up = sorted(self.V0)
        return [(k, d, up if d == "up" else up[::-1]) for k in self.kappas for d in directions]


def _key(spec: SweepSpec, p: ContinuumParameters, t_end: float, start: str) -> str:
    determined_by = {
        "model": spec.model,
        "physics": p.as_dict(),
        "noise_rate": spec.noise_rate,
        "t_end": t_end,
        "start": start,
    }
    if spec.settings:
        determined_by["settings"] = spec.settings
    return content_key(determined_by)


def _first_state(spec: SweepSpec, p: ContinuumParameters, direction: str):
    """The state the first point of a chain starts from: rest (None) or steady sliding (the
    steady state of the model the registry names as the chain model's ``sliding_start``)."""
    start = spec.model_entry.sliding_start
    if direction == "up" or start is None:
        return None, "rest"
    solver = registry.get(start)
    settings = {k: v for k, v in spec.model_settings().items() if k in solver.option_names}
    state = solver.steady_state(p, Noise(rate=spec.noise_rate), solver.settings(settings))
    return state, ("sliding" if state is not None else "rest")


def _row(spec, run, direction, index, key) -> dict:
    """The point's row of the sweep table (:data:`stickslip.core.sweeptable.COLUMNS`): the
    point's parameters and place, then its slip statistics by their keys, and the column
    named after the observable V_m its mean (the registry's key), or the largest V of the
    second half when the plate does not slip."""
    stats = slip_statistics(run)
    s = run.series
    v_m = get("V_m")
    if stats["n_slips"] > 0:
        stats[v_m.name] = stats[v_m.mean_key]
    else:
        stats[v_m.name] = float(s.V[s.t >= 0.5 * s.t[-1]].max())
    p = run.parameters
    point = {
        "model": spec.model,
        "kappa": p["kappa"],
        "m": p["m"],
        "direction": direction,
        "index": index,
        "V0": p["V0"],
        "t_end": p["t_end"],
        "wall_time_s": run.wall_time_s,
        "key": key,
    }
    return {c: point[c] if c in point else stats[c] for c in COLUMNS}


@dataclass(frozen=True)
class PointResult:
    """A finished point: its table row, and what the next point of its chain starts from."""

    row: dict
    key: str
    final_state: dict | None
    reused: bool


def _run_model(spec: SweepSpec, p: ContinuumParameters, t_end: float, initial, path: Path):
    """The point's run, from ``initial`` (None: rest); a model that runs in a process of its
    own writes ``path`` itself."""
    model = spec.model_entry
    return model.run(
        p,
        Noise(rate=spec.noise_rate),
        spec.model_settings(),
        t_end=t_end,
        initial=initial,
        out=path if model.separate_process else None,
    )


def _finished_run(spec: SweepSpec, path: Path):
    """The run in ``path`` if it is a complete point that a chain can continue from (an
    in-process run with its final state, an MD run with its checkpoints beside it)."""
    if not path.exists():
        return None
    try:
        run = load_run(path)
    except RunFileError:
        return None
    if not run.complete:
        return None
    return run if spec.model_entry.separate_process or run.final_state is not None else None


def _next_state(spec: SweepSpec, run, path: Path) -> dict | None:
    """What the next point of the chain starts from: its final state, or (a model run in
    processes of its own) its run file."""
    return {"run_file": str(path)} if spec.model_entry.separate_process else run.final_state


def run_point(
    spec: SweepSpec,
    folder: str,
    kappa: float,
    direction: str,
    index: int,
    V0: float,
    previous: PointResult | None,
) -> PointResult:
    """Run (or reuse) one point of a chain, continuing from ``previous`` (None: the first).

    The point's file ``folder/points/KEY.h5`` is reused when it holds a complete run, so a
    finished point is never run again; otherwise the model runs and the file is written
    atomically.
    """
    p = spec.parameters(V0, kappa)
    t_end = spec.t_point or max(point_duration(p, spec.cycles), spec.t_min)
    if previous is None:
        state, start = _first_state(spec, p, direction)
    else:
        state, start = previous.final_state, previous.key
    key = _key(spec, p, t_end, start)
    path = Path(folder) / "points" / f"{key}.h5"
    run = _finished_run(spec, path)
    reused = run is not None
    if not reused:
        run = _run_model(spec, p, t_end, state, path)
        run.attrs.update({"sweep_direction": direction, "sweep_index": index, "sweep_start": start})
        write_run(path, run)
    row = _row(spec, run, direction, index, key)
    return PointResult(row, key, _next_state(spec, run, path), reused)


def run_sweep(
    spec: SweepSpec,
    folder: str | os.PathLike,
    jobs: int | None = None,
    progress: bool = True,
    scheduler: str | None = None,
    workers: int | None = None,
) -> list[dict]:
    """Run a sweep into ``folder`` (resuming what is there); returns and writes the table
    (the rows chain by chain, each chain's in its order).

    The chains go through :func:`stickslip.campaigns.backend.run_chains`, each point a
    :func:`run_point` continuing from the one before. Without ``scheduler`` they run in a
    local process pool of ``jobs`` processes (default: the cores), one chain per process.
    With ``scheduler`` the points run as tasks on a Dask cluster
    (:mod:`stickslip.campaigns.sweep_dask`): ``"local"`` starts one with ``workers``
    processes on this machine, anything else is the address of a running scheduler whose
    workers see ``folder`` at the same path. Either way the table is written here only.
    """
    folder = Path(folder).resolve()
    shown = _PointProgress(spec, progress)
    chains = spec.chains()
    work = [
        [(spec, str(folder), kappa, direction, index, V0) for index, V0 in enumerate(values)]
        for kappa, direction, values in chains
    ]

    def opened(where: str | None) -> None:
        _prepare(spec, folder)
        if where is not None:
            shown.say(f"{shown.total} points in {len(chains)} chains {where}")

    points = run_chains(
        run_point,
        work,
        jobs=jobs,
        scheduler=scheduler,
        workers=workers,
        on_link=lambda chain, link, point: shown(point.row, point.reused),
        on_open=opened,
    )
    rows = [point.row for chain in points for point in chain]
    write_table(rows, folder / "sweep.csv")
    remove_temporaries(folder / "points")  # left by writers killed mid-write; none runs now
    return rows


def _prepare(spec: SweepSpec, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sweep.json").write_text(json.dumps(asdict(spec), indent=2))


class _PointProgress:
    """Progress of a sweep on standard error: ``shown(row, reused)`` after each point."""

    def __init__(self, spec: SweepSpec, progress: bool):
        self.total = sum(len(v) for *_, v in spec.chains())
        self.done = 0
        self.progress = progress
        self.start = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def say(self, text: str) -> None:
        if self.progress:
            print(f"[sweep] {text}", file=sys.stderr)

    def __call__(self, row: dict, reused: bool) -> None:
        self.done += 1
        self.say(
            f"{self.done}/{self.total} kappa = {row['kappa']:g} {row['direction']} "
            f"V0 = {row['V0']:.4g}: {row['regime']}{' (reused)' if reused else ''}, "
            f"{self.elapsed():.0f} s"
        )
