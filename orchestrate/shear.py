"""The sheared run: the shearing deck driven in chunks, streamed into the run format.

LAMMPS records the plate's series (t, x, V, sigma, F, Delta, plate height) every
``n_series`` steps into a ``fix vector``; after each chunk of ``n_sample`` steps this module
reads the new rows and one sample of the per-contact forces and grain velocities, bins them by
depth (:mod:`orchestrate.profiles`) and, every ``samples_per_profile`` samples, stores one
profile of rho and v. The series are per unit plate length in the paper's units (see
:mod:`stickslip.runformat`): sigma is the x force of the grains on the plate over Lx (the
plate's total x force minus the spring's), F = K Delta/Lx, Delta = Delta0 + V0 t - x.
"""

from __future__ import annotations

import math
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from orchestrate import mpi
from orchestrate.decks import SHEAR_DECK, render_shear
from orchestrate.engine import Engine, LammpsError
from orchestrate.packing import Packing
from orchestrate.parameters import MDParameters
from orchestrate.profiles import DepthBins, ProfileAccumulator
from orchestrate.snapshot import Snapshot, take_snapshot
from stickslip.runformat import Profiles, Run, Series

SERIES_COLUMNS = ("t", "x", "V", "sigma", "F", "Delta", "plate_height")
HISTORY_LOST = 0.5  # restored/written tangential force below this: the history was lost


def _check_history(eng: Engine, packing: Packing) -> float:
    """The fraction of the packing's tangential contact force that the restart restored
    (the deck's ``run 0`` summed it at step 0); refuse to run if the history was lost.

    With the plain pair style the restart restores the history exactly (to 1e-6 here); with
    the OpenMP variant LAMMPS restores it only approximately (about 98 % measured), which is
    recorded in the run file and warned about.
    """
    restored = eng.global_scalar("ft_sum")
    written = packing.summary["ft_sum"]
    fraction = restored / written if written > 0 else 1.0
    exact = abs(fraction - 1.0) <= 1e-6
    variant = packing.summary["style_variant"]
    if fraction < HISTORY_LOST or (variant == "" and not exact):
        raise LammpsError(
            f"the contacts' tangential forces sum to {restored:.6g} after reading the packing, "
            f"{written:.6g} when it was written: LAMMPS did not restore the contact history. "
            "It restores it only into the first granular pair style of a process, and only "
            "for the same style variant: run one sheared run per process (stickslip md does)"
            f" (packing {packing.folder}, variant {variant!r})",
            "read_restart",
        )
    if not exact:
        warnings.warn(
            f"the restart restored {100 * fraction:.2f} % of the packing's tangential contact "
            f"force (pair-style variant {variant!r}); the run starts slightly perturbed",
            stacklevel=3,
        )
    return fraction


class _Recorder:
    """Series rows and profiles gathered so far, and the run they make."""

    def __init__(self, p: MDParameters, bins: DepthBins, attrs: dict):
        self.p = p
        self.bins = bins
        self.attrs = attrs
        self.rows: list[np.ndarray] = []
        self.profile_t: list[float] = []
        self.rho: list[np.ndarray] = []
        self.v: list[np.ndarray] = []

    def add_rows(self, window: np.ndarray, expected: int) -> None:
        """Keep the rows of ``window`` that are newer than the last kept one.

        ``fix vector`` keeps a window of its latest rows, as long as the first run's; the rows
        a chunk added are its last ones. ``expected`` guards that reading.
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
        n_y = self.bins.n
        profiles = Profiles(
            y=self.bins.centres,
            t=np.asarray(self.profile_t, dtype=float),
            rho=np.asarray(self.rho, dtype=np.float32).reshape(-1, n_y),
            v=np.asarray(self.v, dtype=np.float32).reshape(-1, n_y),
        )
        return Run(
            model="md",
            parameters=self.p.run_parameters(),
            series=series,
            profiles=profiles,
            seed=self.p.seed,
            wall_time_s=wall_time,
            complete=complete,
            attrs=dict(self.attrs),
        )


def run_md(
    p: MDParameters,
    packing: Packing,
    *,
    threads: int = 1,
    progress: Callable[[float, float], None] | None = None,
    log: str | Path | None = None,
    checkpoint: Callable[[Run], None] | None = None,
    checkpoint_every_s: float = 600.0,
    on_snapshot: Callable[[Snapshot], None] | None = None,
) -> Run | None:
    """Shear the packing for ``p.t_end`` and return the run (None on MPI ranks other than 0).

    Parameters
    ----------
    p : MDParameters
        The run.
    packing : Packing
        The prepared packing (:func:`orchestrate.packing.ensure_packing`).
    threads : int
        OpenMP threads per rank.
    progress : callable or None
        ``progress(t, t_end)``, called after each chunk on rank 0.
    log : path or None
        LAMMPS log file.
    checkpoint : callable or None
        Called on rank 0 with the run so far (``complete`` False) every
        ``checkpoint_every_s`` seconds of wall time, e.g. to write a partial run file.
    on_snapshot : callable or None
        Called on every rank with each snapshot (this rank's share), e.g. for diagnostics.
    """
    start = time.perf_counter()
    root = mpi.rank() == 0
    with tempfile.TemporaryDirectory(prefix="stickslip-md-") as tmp, Engine(threads, log) as eng:
        deck = render_shear(p, str(packing.restart), outputs="python")
        (Path(tmp) / SHEAR_DECK).write_text(deck)
        eng.file(Path(tmp) / SHEAR_DECK)
        history_restored = _check_history(eng, packing)
        bins = DepthBins(p.bin_width, max(1, math.ceil(packing.layer_depth / p.bin_width)))
        acc = ProfileAccumulator(bins)
        attrs = {
            "n_steps": p.n_steps,
            "lammps_version": eng.version,
            "packing_key": packing.key,
            "packing_prepared_now": packing.prepared_now,
            "mpi_ranks": mpi.size(),
            "omp_threads": threads,
            "grains": p.grains,
            "deck": deck,
            "contact_history_restored": history_restored,
        }
        rec = _Recorder(p, bins, attrs)
        done, last_checkpoint, run_time = 0, time.perf_counter(), 0.0
        while done < p.n_steps:
            chunk = min(p.n_sample, p.n_steps - done)
            tick = time.perf_counter()
            eng.command(f"run {chunk} pre {'yes' if done == 0 else 'no'} post no")
            run_time += time.perf_counter() - tick
            if done == 0:
                window = chunk // p.n_series + 1
            rec.add_rows(eng.fix_array("series", window, len(SERIES_COLUMNS)), chunk // p.n_series)
            done += chunk
            t = done * p.time_step
            snap = take_snapshot(eng, t)
            acc.add_snapshot(snap, p.mu)
            if on_snapshot is not None:
                on_snapshot(snap)
            if len(acc.times) == p.samples_per_profile or done == p.n_steps:
                rho, v = acc.profiles(mpi.allreduce_sum(acc.counts))
                rec.profile_t.append(float(np.mean(acc.times)))
                rec.rho.append(rho)
                rec.v.append(v)
                acc.reset()
            if root and progress is not None:
                progress(t, p.n_steps * p.time_step)
            if root and checkpoint is not None:
                if time.perf_counter() - last_checkpoint > checkpoint_every_s:
                    checkpoint(rec.run(time.perf_counter() - start, complete=False))
                    last_checkpoint = time.perf_counter()
        rec.attrs["lammps_run_time_s"] = run_time
        rec.attrs["steps_per_second"] = p.n_steps / run_time if run_time > 0 else math.nan
    if not root:
        return None
    return rec.run(time.perf_counter() - start, complete=True)
