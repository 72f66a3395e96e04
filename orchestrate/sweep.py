"""V0 sweeps with continuation, parallel chains and resume (``stickslip sweep``).

A sweep is a set of *chains*: for each kappa and each direction ("up": increasing V0, "down":
decreasing), the points are run in order and each starts from the final state of the one
before, so that a coexistence window shows as two branches. The first point of an up chain
starts from rest (stuck, spring unloaded); the first of a down chain starts from steady
sliding where the model has such a state (else from rest). Chains are independent and run
in parallel over the machine's cores.

Every point is keyed by a hash of what determines it (model, physics, noise, run length,
numerics, and the key of the point it continues from) and written to ``DIR/points/KEY.h5``
(the common run format, atomically). A sweep started again in the same folder reuses every
finished point and runs only the rest: an interrupted sweep loses at most the points that
were running. The results are gathered into ``DIR/sweep.csv`` (one row per point).

The MD model is not swept yet: continuing a sheared MD state needs restart files of the
sheared run, which :mod:`orchestrate.shear` does not write.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from analysis import load_run
from analysis.slips import slip_statistics
from continuum.parameters import ContinuumParameters, Noise
from stickslip.runformat import RunFileError, write_run
from stickslip.sweeptable import write_table
from stickslip.validation import (
    ParameterError,
    in_range,
    non_negative,
    one_of,
    positive,
    raise_problems,
)

MODELS = ("reduced", "pde")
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
    kappa; ``t_point`` None means :func:`point_duration`, at least ``t_min`` (near the loss
    of stability of sliding, oscillations decay over hundreds of time units)."""

    model: str
    V0: tuple[float, ...]
    kappas: tuple[float, ...]
    direction: str = "both"
    noise_rate: float = 1e-4
    physics: dict = field(default_factory=dict)
    t_point: float | None = None
    cycles: int = 3
    t_min: float = 0.0

    def __post_init__(self) -> None:
        raise_problems(
            [
                one_of("model", self.model, MODELS),
                one_of("direction", self.direction, DIRECTIONS),
                in_range("cycles", self.cycles, 1, 1000),
                None if self.t_point is None else positive("t_point", self.t_point),
                non_negative("t_min", self.t_min),
                *(positive("kappa", k) for k in self.kappas),
            ]
        )
        for V0, kappa in ((self.V0[0], self.kappas[0]), (self.V0[-1], self.kappas[-1])):
            self.parameters(V0, kappa)  # validates the physics before any work
        Noise(rate=self.noise_rate)

    def parameters(self, V0: float, kappa: float) -> ContinuumParameters:
        return ContinuumParameters(**{**self.physics, "V0": float(V0), "kappa": float(kappa)})

    def chains(self) -> list[tuple[float, str, list[float]]]:
        """(kappa, direction, V0 values in order) for every chain."""
        directions = ("up", "down") if self.direction == "both" else (self.direction,)
        up = sorted(self.V0)
        return [(k, d, up if d == "up" else up[::-1]) for k in self.kappas for d in directions]


def _key(spec: SweepSpec, p: ContinuumParameters, t_end: float, start: str) -> str:
    text = json.dumps(
        {
            "model": spec.model,
            "physics": p.as_dict(),
            "noise_rate": spec.noise_rate,
            "t_end": t_end,
            "start": start,
        },
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _first_state(spec: SweepSpec, p: ContinuumParameters, direction: str):
    """The state the first point of a chain starts from: rest (None) or steady sliding."""
    if direction == "up":
        return None, "rest"
    if spec.model == "reduced":
        from continuum.reduced import ReducedFrontModel

        state = ReducedFrontModel(p, spec.noise_rate).sliding_state()
    else:
        from continuum.sliding import SlidingSolveError, steady_sliding

        try:
            s = steady_sliding(p)
        except SlidingSolveError:
            s = None
        state = None if s is None else {"rho": s.rho, "Delta": -s.sigma / p.kappa, "V": p.V0}
    return state, ("sliding" if state is not None else "rest")


def _run_model(spec: SweepSpec, p: ContinuumParameters, t_end: float, initial):
    noise = Noise(rate=spec.noise_rate)
    if spec.model == "reduced":
        from continuum.reduced import run_reduced

        return run_reduced(p, noise, t_end=t_end, initial=initial)
    from continuum.pde import run_pde

    return run_pde(p, noise, t_end=t_end, initial=initial)


def _row(spec, run, direction, index, key) -> dict:
    stats = slip_statistics(run)
    s = run.series
    if stats["n_slips"] > 0:
        V_m = stats["v_max_mean"]
    else:
        V_m = float(s.V[s.t >= 0.5 * s.t[-1]].max())
    p = run.parameters
    return {
        "model": spec.model,
        "kappa": p["kappa"],
        "m": p["m"],
        "direction": direction,
        "index": index,
        "V0": p["V0"],
        "regime": stats["regime"],
        "n_slips": stats["n_slips"],
        "period_mean": stats["period_mean"],
        "slip_duration_mean": stats["slip_duration_mean"],
        "V_m": V_m,
        "onset_stress_ratio_mean": stats["onset_stress_ratio_mean"],
        "stress_ratio_mean": stats["stress_ratio_mean"],
        "v_mean": stats["v_mean"],
        "t_end": p["t_end"],
        "wall_time_s": run.wall_time_s,
        "key": key,
    }


def run_chain(
    spec: SweepSpec, folder: str, kappa: float, direction: str, values: list[float], on_point=None
) -> list[dict]:
    """Run (or reuse) the points of one chain in order; returns their table rows.

    ``on_point(row, reused)`` is called after each point.
    """
    points = Path(folder) / "points"
    points.mkdir(parents=True, exist_ok=True)
    rows = []
    state, start = None, None
    for index, V0 in enumerate(values):
        p = spec.parameters(V0, kappa)
        t_end = spec.t_point or max(point_duration(p, spec.cycles), spec.t_min)
        if index == 0:
            state, start = _first_state(spec, p, direction)
        key = _key(spec, p, t_end, start)
        path = points / f"{key}.h5"
        reused = False
        run = None
        if path.exists():
            try:
                run = load_run(path)
                reused = run.complete and run.final_state is not None
            except RunFileError:
                run = None
        if not reused:
            run = _run_model(spec, p, t_end, state)
            run.attrs.update(
                {"sweep_direction": direction, "sweep_index": index, "sweep_start": start}
            )
            write_run(path, run)
        row = _row(spec, run, direction, index, key)
        rows.append(row)
        if on_point is not None:
            on_point(row, reused)
        state, start = run.final_state, key
    return rows


def _chain_task(args):
    spec, folder, kappa, direction, values = args
    return run_chain(spec, folder, kappa, direction, values)


def run_sweep(
    spec: SweepSpec, folder: str | os.PathLike, jobs: int | None = None, progress: bool = True
) -> list[dict]:
    """Run a sweep into ``folder`` (resuming what is there); returns and writes the table."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sweep.json").write_text(json.dumps(asdict(spec), indent=2))
    chains = spec.chains()
    jobs = min(jobs or os.cpu_count() or 1, len(chains))
    start = time.perf_counter()
    rows: list[dict] = []
    if jobs == 1:
        done = [0]
        total = sum(len(v) for *_, v in chains)

        def report(row, reused):
            done[0] += 1
            if progress:
                _report(row, reused, done[0], total, start)

        for kappa, direction, values in chains:
            rows += run_chain(spec, str(folder), kappa, direction, values, report)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(_chain_task, (spec, str(folder), k, d, v)) for k, d, v in chains]
            for future in as_completed(futures):
                chain_rows = future.result()
                rows += chain_rows
                if progress:
                    first = chain_rows[0]
                    print(
                        f"[sweep] chain kappa = {first['kappa']:g} {first['direction']}: "
                        f"{len(chain_rows)} points, {time.perf_counter() - start:.0f} s",
                        file=sys.stderr,
                    )
    write_table(rows, folder / "sweep.csv")
    return rows


def _report(row, reused, done, total, start):
    print(
        f"[sweep] {done}/{total} kappa = {row['kappa']:g} {row['direction']} "
        f"V0 = {row['V0']:.4g}: {row['regime']}{' (reused)' if reused else ''}, "
        f"{time.perf_counter() - start:.0f} s",
        file=sys.stderr,
    )
