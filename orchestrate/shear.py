"""The sheared run: the shearing deck driven in chunks, streamed into the run format.

LAMMPS records the plate's series (t, x, V, sigma, F, Delta, plate height) every
``n_series`` steps into a ``fix vector``; after each chunk of ``n_sample`` steps this module
reads the new rows and one sample of the per-contact forces and grain velocities, bins them by
depth (:mod:`stickslip.orchestrate.profiles`) and, every ``samples_per_profile`` samples,
stores one profile of rho and v; each sample also gives one row of the surface layer's velocity
along x and of the grains holding the plate (:mod:`stickslip.orchestrate.surface`). The series
are per unit plate length in the paper's units (see :mod:`stickslip.core.runformat`): sigma is
the x force of the grains on the plate over Lx (the plate's total x force minus the spring's),
F = K Delta/Lx, Delta = Delta0 + V0 t - x.
"""

from __future__ import annotations

import json
import math
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np

from stickslip.core.runformat import Run, Series
from stickslip.orchestrate import mpi
from stickslip.orchestrate.checkpoint import ATTRIBUTE as CHECKPOINT_ATTRIBUTE
from stickslip.orchestrate.checkpoint import (
    FIRST_DRIVE_FIX,
    Checkpoint,
    SavedRun,
    next_drive_fix,
    remove_stale,
    write_restart,
)
from stickslip.orchestrate.decks import SHEAR_DECK, TRAJECTORY_NAME, render_shear
from stickslip.orchestrate.engine import Engine, LammpsError
from stickslip.orchestrate.packing import Packing
from stickslip.orchestrate.parameters import MDParameters
from stickslip.orchestrate.profiles import DepthBins, ProfileAccumulator, ProfileRecord
from stickslip.orchestrate.snapshot import Snapshot, take_snapshot
from stickslip.orchestrate.surface import SurfaceRecord, surface_row
from stickslip.orchestrate.timing import RunTiming

SERIES_COLUMNS = ("t", "x", "V", "sigma", "F", "Delta", "plate_height")
HISTORY_LOST = 0.5  # restored/written tangential force below this: the history was lost
HISTORY_TOLERANCE = 1e-3  # |restored/written - 1| above this: not restored as written


def _check_history(
    eng: Engine, written: float, variant: str, source: str, kt_scale: float = 1.0
) -> float:
    """The fraction of the tangential contact force that the restart file restored (the
    deck's ``run 0`` summed it; ``written`` is the sum when the file was written); refuse to
    run if the history was lost.

    A run from a state at another kn (``kt_scale``, the new kt over the state's;
    :data:`~stickslip.orchestrate.launch.STATE_MAY_CHANGE`) pushes the same tangential
    displacements with the new kt, so the fraction is taken of ``kt_scale * written``; the
    contacts' damping forces do not scale, so there it is not 1 (1.020 measured from a state
    of the cheap branched scene, kn 2e5 to 2e4): only the lost-history floor applies, and the
    fraction is recorded.

    Both sums are taken at a setup of the same state (the preparation deck's and the
    checkpoint's ``run 0`` before ``write_restart noinit``), so with the plain pair style the
    history comes back to round-off (packings: within 1e-15, measured; a plain
    ``write_restart`` after a run loses the history of contacts with ghost partners, 0.8 % to
    1.5 % of the force, docs/md.md); with the OpenMP variant
    LAMMPS restores it only approximately (about 98 % measured). The fraction goes into the
    run file; beyond ``HISTORY_TOLERANCE`` it is refused (plain) or warned about (OpenMP).
    """
    restored = eng.global_scalar("ft_sum")
    written *= kt_scale
    fraction = restored / written if written > 0 else 1.0
    exact = abs(fraction - 1.0) <= HISTORY_TOLERANCE or kt_scale != 1.0
    if fraction < HISTORY_LOST or (variant == "" and not exact):
        raise LammpsError(
            f"the contacts' tangential forces sum to {restored:.6g} after reading {source}, "
            f"{written:.6g} when it was written: LAMMPS did not restore the contact history. "
            "It restores it only into the first granular pair style of a process, and only "
            "for the same style variant: run one sheared run per process (stickslip md does)"
            f" (variant {variant!r}); a restart file written by a plain write_restart after a "
            "run (no run 0 and noinit) also loses the history of contacts with ghost atoms",
            "read_restart",
        )
    if not exact:
        warnings.warn(
            f"the restart restored {100 * fraction:.2f} % of the tangential contact force of "
            f"{source} (pair-style variant {variant!r}); the run starts slightly perturbed",
            stacklevel=3,
        )
    return fraction


class RunStopped(Exception):
    """A signal ended the run between two chunks (raised on every rank).

    Attributes
    ----------
    signal : int
        The signal's number (the largest over the ranks that got one).
    t : float
        Time reached [sqrt(d_p/g)]; the run file and its restart file end there when the run
        writes checkpoints.
    checkpointed : bool
        Whether that final checkpoint was written.
    """

    def __init__(self, signal: int, t: float, checkpointed: bool):
        self.signal, self.t, self.checkpointed = signal, t, checkpointed
        super().__init__(f"stopped by signal {signal} at t = {t:g}")


class _Recorder:
    """Series rows and profiles gathered so far, and the run they make."""

    def __init__(self, p: MDParameters, bins: DepthBins, attrs: dict):
        self.p = p
        self.bins = bins
        self.attrs = attrs
        self.rows: list[np.ndarray] = []
        self.profiles = ProfileRecord(bins)
        self.surface = SurfaceRecord(p.Lx)

    def continue_from(self, run: Run) -> None:
        """Start from the series, profiles and surface rows of ``run`` (a run being
        continued)."""
        s = run.series
        self.rows = [
            np.column_stack([s.t, s.x, s.V, s.sigma, s.F, s.Delta, s.extra["plate_height"]])
        ]
        self.profiles.continue_from(run.profiles)
        self.surface.continue_from(run.surface)

    def add_rows(self, window: np.ndarray, expected: int) -> None:
        """Keep the rows of ``window`` that are newer than the last kept one.

        ``fix vector`` keeps its latest rows in a ring of one chunk's rows and the one before
        (its ``nmax``); ``window`` is that ring, oldest first. ``expected`` guards the reading.
        """
        last = self.rows[-1][-1, 0] if self.rows else -np.inf
        new = window[window[:, 0] > last + 0.5 * self.p.time_step]
        if len(new) != expected + (0 if self.rows else 1):
            raise RuntimeError(
                f"fix vector gave {len(new)} new series rows, expected {expected}: "
                "LAMMPS's fix vector behaves differently than this module assumes"
            )
        self.rows.append(new)

    def run(self, wall_time: float, complete: bool) -> Run:
        data = np.concatenate(self.rows) if self.rows else np.empty((0, len(SERIES_COLUMNS)))
        col = dict(zip(SERIES_COLUMNS, data.T, strict=True))
        series = Series(
            t=col["t"],
            x=col["x"],
            V=col["V"],
            sigma=col["sigma"],
            F=col["F"],
            Delta=col["Delta"],
            extra={"plate_height": col["plate_height"]},
        )
        return Run(
            model="md",
            parameters=self.p.run_parameters(),
            series=series,
            profiles=self.profiles.profiles(),
            seed=self.p.seed,
            wall_time_s=wall_time,
            complete=complete,
            attrs=dict(self.attrs),
            surface=self.surface.surface(),
        )


def run_md(
    p: MDParameters,
    packing: Packing | None = None,
    *,
    state: SavedRun | None = None,
    resume: SavedRun | None = None,
    threads: int = 1,
    progress: Callable[[float, float], None] | None = None,
    log: str | Path | None = None,
    run_file: Path | None = None,
    restart_every: int = 200_000,
    on_checkpoint: Callable[[Run], None] | None = None,
    stop: Callable[[], int] | None = None,
    on_snapshot: Callable[[Snapshot], None] | None = None,
    trajectory: str | Path = TRAJECTORY_NAME,
) -> Run | None:
    """Shear for ``p.t_end`` and return the run (None on MPI ranks other than 0).

    The run starts from one of: ``packing`` (t = 0 at the prepared packing), ``state``
    (t = 0 at another run's saved state: its plate, grains, contacts and spring deflection,
    which ``p.Delta_start`` must carry), or ``resume`` (a run continued from its checkpoint:
    t, x, Delta, the series and profiles go on; ``p`` must be that run's parameters).

    Parameters
    ----------
    p : MDParameters
        The run.
    packing : Packing or None
        The prepared packing (:func:`stickslip.orchestrate.packing.ensure_packing`).
    state, resume : SavedRun or None
        A run file and its latest checkpoint (:class:`stickslip.orchestrate.checkpoint.SavedRun`).
    threads : int
        OpenMP threads per rank.
    progress : callable or None
        ``progress(t, t_end)``, called after each chunk on rank 0.
    log : path or None
        LAMMPS log file.
    run_file : Path or None
        The run file: checkpoints (restart files beside it, :mod:`stickslip.orchestrate.checkpoint`)
        are written every ``restart_every`` steps (rounded up to whole contact samples), at
        the end, and when ``stop`` asks. None: no checkpoints.
    on_checkpoint : callable or None
        Called on rank 0 with the run up to each checkpoint (``complete`` True at the end),
        after its restart file is written: it writes the run file. Older restart files are
        deleted after it returns.
    stop : callable or None
        Called on every rank after each chunk; a non-zero return (a signal number) on any
        rank ends the run there: a checkpoint is written and :class:`RunStopped` raised.
    on_snapshot : callable or None
        Called on every rank with each snapshot (this rank's share), e.g. for diagnostics.
    trajectory : path
        The LAMMPS dump that ``p.dump_interval`` (if not 0) writes.
    """
    if sum(x is not None for x in (packing, state, resume)) != 1:
        raise ValueError("run_md starts from exactly one of packing, state, resume")
    start = time.perf_counter()
    root = mpi.rank() == 0
    saved = state or resume
    if saved is None:
        restart, written, kt_scale = packing.restart, packing.summary["ft_sum"], 1.0
        variant, layer_depth = packing.summary["style_variant"], packing.layer_depth
        source = f"the packing {packing.folder}"
    else:
        restart, written = saved.restart, saved.checkpoint.ft_sum
        kt_scale = p.kt / (saved.parameters["kt_ratio"] * saved.parameters["kn"])
        variant = saved.run.attrs["pair_style_variant"]
        layer_depth = saved.run.attrs["layer_depth"]
        source = f"the state of {saved.path} at t = {saved.t:g}"
    if resume is not None:
        drive_fix = resume.checkpoint.drive_fix
    elif state is not None:
        drive_fix = next_drive_fix(state.checkpoint.drive_fix)
    else:
        drive_fix = FIRST_DRIVE_FIX
    with tempfile.TemporaryDirectory(prefix="stickslip-md-") as tmp, Engine(threads, log) as eng:
        deck = render_shear(
            p,
            str(restart),
            outputs="python",
            trajectory=str(trajectory),
            resume=None if resume is None else resume.checkpoint,
            drive_fix=drive_fix,
        )
        (Path(tmp) / SHEAR_DECK).write_text(deck)
        eng.file(Path(tmp) / SHEAR_DECK)
        done = eng.step
        if resume is not None and done != resume.checkpoint.step:
            raise LammpsError(
                f"{restart} holds step {done}, the run file's checkpoint step "
                f"{resume.checkpoint.step}: the restart file does not belong to {resume.path}",
                "read_restart",
            )
        history_restored = _check_history(eng, written, variant, source, kt_scale)
        if resume is None:
            bins = DepthBins(p.bin_width, max(1, math.ceil(layer_depth / p.bin_width)))
        else:
            bins = DepthBins(p.bin_width, len(resume.run.profiles.y))
        acc = ProfileAccumulator(bins)
        offsets = {"x_start": eng.variable("x_start"), "x_rest": eng.variable("x_rest")}
        rec = _Recorder(p, bins, _origin(packing, state, resume, deck))
        rec.attrs.update(
            n_steps=p.n_steps,
            lammps_version=eng.version,
            mpi_ranks=mpi.size(),
            omp_threads=threads,
            grains=p.grains,
            contact_history_restored=history_restored,
            md_parameters_json=json.dumps(asdict(p)),
            pair_style_variant=variant,
            layer_depth=layer_depth,
        )
        if resume is None:
            timing, wall_before = RunTiming(), 0.0
        else:
            rec.continue_from(resume.run)
            if root:  # a checkpoint before the mobilisation counts holds the first 4 rows
                saved = np.asarray(resume.checkpoint.profile_counts)
                acc.counts[: len(saved)] = saved
            acc.times = list(resume.checkpoint.profile_times)
            timing = RunTiming.resumed(resume.run.attrs, done)
            wall_before = resume.run.wall_time_s
        first_step, last_restart, setup = done, done, True  # (setup: the first chunk's)
        while done < p.n_steps:
            chunk = min(p.n_sample, p.n_steps - done)
            with timing.chunk(chunk):
                eng.command(f"run {chunk} pre {'yes' if setup else 'no'} post no")
            done += chunk
            window = min(p.n_sample, done - first_step) // p.n_series + 1
            rec.add_rows(eng.fix_array("series", window, len(SERIES_COLUMNS)), chunk // p.n_series)
            t = done * p.time_step
            snap = take_snapshot(eng, t)
            acc.add_snapshot(snap, p.mu)
            if rec.surface.on:
                rec.surface.add(t, mpi.allreduce_sum(surface_row(snap, p.Lx, p.mu)))
            if on_snapshot is not None:
                on_snapshot(snap)
            if len(acc.times) == p.samples_per_profile or done == p.n_steps:
                rec.profiles.close(mpi.allreduce_sum(acc.counts), acc.times)
                acc.reset()
            if root and progress is not None:
                progress(t, p.n_steps * p.time_step)
            signal = int(mpi.allreduce_max(np.array([stop() if stop else 0.0]))[0])
            finished = done == p.n_steps
            setup = False
            if run_file is not None and (
                finished or signal or done - last_restart >= restart_every
            ):
                rec.attrs.update(timing.attrs())
                ckpt = _save_state(eng, run_file, done, acc, offsets, drive_fix)
                rec.attrs[CHECKPOINT_ATTRIBUTE] = ckpt.to_json()
                if root:
                    wall = wall_before + time.perf_counter() - start
                    if on_checkpoint is not None:
                        on_checkpoint(rec.run(wall, complete=finished))
                    remove_stale(run_file, keep=ckpt.restart)
                last_restart = done
            if signal and not finished:
                raise RunStopped(signal, t, run_file is not None)
        rec.attrs.update(timing.attrs())
    if not root:
        return None
    return rec.run(wall_before + time.perf_counter() - start, complete=True)


def _save_state(
    eng: Engine, run_file: Path, step: int, acc: ProfileAccumulator, offsets: dict, drive_fix: str
) -> Checkpoint:
    """Write the restart file of ``step`` (on every rank) and describe it.

    A setup with no step first (``run 0``) puts the contact history into the atoms for
    ``write_restart`` (:func:`stickslip.orchestrate.checkpoint.write_restart`) and sums the
    contacts'
    tangential forces as they are written. The setup recomputes the forces from full-step
    velocities, so the run goes on slightly perturbed, as a resumed run does.
    """
    eng.command("run 0 pre yes post no")
    ft_sum = eng.global_scalar("ft_sum")
    counts = mpi.allreduce_sum(acc.counts)
    name = write_restart(eng, run_file, step)
    return Checkpoint(
        restart=name,
        step=step,
        ft_sum=ft_sum,
        drive_fix=drive_fix,
        profile_counts=counts.tolist(),
        profile_times=[float(t) for t in acc.times],
        **offsets,
    )


def _origin(
    packing: Packing | None, state: SavedRun | None, resume: SavedRun | None, deck: str
) -> dict:
    """The run file attributes that say where the run started (a continued run keeps its
    attributes and adds the time it was continued from)."""
    if resume is not None:
        attrs = dict(resume.run.attrs)
        before = list(np.atleast_1d(attrs.get("resumed_at_t", [])))
        attrs.update(deck_resumed=deck, resumed_at_t=np.asarray([*before, resume.t]))
        return attrs
    if state is not None:
        return {
            "deck": deck,
            "packing_key": state.run.attrs["packing_key"],
            "packing_prepared_now": False,
            "from_state": str(state.path),
            "from_state_t": state.t,
        }
    return {"deck": deck, "packing_key": packing.key, "packing_prepared_now": packing.prepared_now}
