"""Rendering the LAMMPS decks from the Jinja templates in ``lmp_inputs/``.

Two templates, one per stage: ``prepare.lmp.j2`` (pour, settle, lay the plate, write a restart
file) and ``shear.lmp.j2`` (read it, pull the plate). Each renders to a plain LAMMPS input
that runs with ``lmp -in DECK`` or ``mpirun -np N lmp -in DECK``. The shearing deck has four
output modes: ``python`` (observables for in-process sampling, no ``run`` command: the
orchestrator runs it in chunks), ``files`` (series and per-contact forces written by LAMMPS
itself, for standalone use), ``series`` (the series alone: the plain deck that
``bench/bench_md.py`` times ``stickslip md`` against) and ``none`` (no outputs but a final
thermo line, for timing).
"""

from __future__ import annotations

import hashlib
from importlib.resources import files
from pathlib import Path
from typing import TYPE_CHECKING

import jinja2

from stickslip.core.atomic import write_text_atomic
from stickslip.orchestrate.parameters import GRAIN_DISC_DENSITY, WALL_DIAMETER, MDParameters

if TYPE_CHECKING:
    from stickslip.orchestrate.checkpoint import Checkpoint

TEMPLATES = files("stickslip.lmp_inputs")  # package data (lmp_inputs/ of the repository)
PREPARE_TEMPLATE = "prepare.lmp.j2"
SHEAR_TEMPLATE = "shear.lmp.j2"
OUTPUT_MODES = ("python", "files", "series", "none")
PREPARE_DECK = "in.prepare"
SHEAR_DECK = "in.shear"
RESTART_NAME = "packing.restart"
SERIES_NAME = "series.txt"
CONTACTS_NAME = "contacts.dump"
TRAJECTORY_NAME = "trajectory.lammpsdump"


def _value(value: object) -> str:
    """A deck value: numbers with 10 significant digits, padded so the comments line up."""
    text = f"{value:.10g}" if isinstance(value, float) else str(value)
    return text.ljust(16)


def _template_source(name: str) -> str | None:
    """A template's text from the package data (None: no such template)."""
    entry = TEMPLATES / name
    return entry.read_text() if entry.is_file() else None


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FunctionLoader(_template_source),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters["g"] = _value
    return env


def template_digest() -> str:
    """Hash of the preparation template's commands (part of the packing cache key).

    Comments, line continuations and spacing are left out (the templates put no ``#`` inside
    quotes), so editing those does not invalidate the cached packings.
    """
    lines = (TEMPLATES / PREPARE_TEMPLATE).read_text().splitlines()
    text = "\n".join(ln.split("#", 1)[0].rstrip() for ln in lines).replace("&\n", " ")
    commands = "\n".join(" ".join(ln.split()) for ln in text.splitlines() if ln.strip())
    return hashlib.sha256(commands.encode()).hexdigest()


def _common(p: MDParameters) -> dict:
    return {
        "Lx": p.Lx,
        "d_lo": p.d_lo,
        "d_hi": p.d_hi,
        "rho_disc": GRAIN_DISC_DENSITY,
        "d_wall": WALL_DIAMETER,
        "n_wall": p.n_wall,
        "kn": p.kn,
        "kt": p.kt,
        "gamma_n": p.gamma_n,
        "gamma_t": p.gamma_t,
        "mu": p.mu,
        "dt": p.time_step,
    }


def render_prepare(p: MDParameters, restart_name: str = RESTART_NAME) -> str:
    """The preparation deck for ``p``, writing the packing to ``restart_name``.

    Returns
    -------
    str
        A plain LAMMPS input (no template syntax left).
    """
    return (
        _environment()
        .get_template(PREPARE_TEMPLATE)
        .render(
            **_common(p),
            grains=p.grains,
            M=p.M,
            dt_factor=p.dt_factor if p.dt is None else p.collision_time / p.time_step,
            seed=p.seed,
            pour_fraction=p.pour_fraction,
            ke_tol=p.ke_tol,
            settle_chunk=p.settle_chunk,
            settle_chunks=p.settle_chunks,
            restart_name=restart_name,
            deck_name=PREPARE_DECK,
        )
    )


def render_shear(
    p: MDParameters,
    restart_path: str,
    outputs: str = "files",
    trajectory: str = TRAJECTORY_NAME,
    *,
    resume: Checkpoint | None = None,
    drive_fix: str = "drive",
) -> str:
    """The shearing deck for ``p``, reading the packing (or a saved state) from
    ``restart_path``.

    Parameters
    ----------
    p : MDParameters
        The run.
    restart_path : str
        Restart file written by the preparation deck (absolute, or relative to where the deck
        runs).
    outputs : str
        ``"python"``, ``"files"``, ``"series"`` or ``"none"`` (see the module docstring).
    trajectory : str
        Where the atoms are dumped every ``p.dump_interval`` (if not 0).
    resume : Checkpoint or None
        Continue the run that wrote this checkpoint (``restart_path`` is its restart file):
        the step counter goes on, x and the spring keep their offsets from the run's start,
        the driver keeps its ``fix move`` ID. None: start at t = 0, x = 0, Delta = Delta0.
    drive_fix : str
        ID of the driver's ``fix move`` when not resuming (a state saved by another run
        needs a new one, :func:`stickslip.orchestrate.checkpoint.next_drive_fix`).
    """
    if outputs not in OUTPUT_MODES:
        raise ValueError(f"outputs = {outputs!r} is not one of {', '.join(OUTPUT_MODES)}")
    return (
        _environment()
        .get_template(SHEAR_TEMPLATE)
        .render(
            **_common(p),
            outputs=outputs,
            restart_path=restart_path,
            K=p.K,
            V0=p.V0,
            Delta0=p.Delta0,
            t_end=p.t_end,
            n_steps=p.n_steps,
            n_series=p.n_series,
            n_sample=p.n_sample,
            series_window=p.n_sample // p.n_series + 1,
            series_name=SERIES_NAME,
            contacts_name=CONTACTS_NAME,
            dump_steps=p.dump_steps,
            resume=None if resume is None else _offsets(resume),
            drive_fix=drive_fix if resume is None else resume.drive_fix,
            dump_name=trajectory,
            deck_name=SHEAR_DECK,
        )
    )


def _offsets(ckpt: Checkpoint) -> dict:
    """x_start and x_rest as LAMMPS reads them back exactly (shortest round-trip text)."""
    return {"x_start": repr(float(ckpt.x_start)), "x_rest": repr(float(ckpt.x_rest))}


def write_decks(p: MDParameters, folder: str | Path, outputs: str = "files") -> list[Path]:
    """Write the preparation and shearing decks into ``folder`` (each atomically).

    The shearing deck reads the restart file the preparation deck writes beside it, so
    ``lmp -in in.prepare && lmp -in in.shear`` run in ``folder`` make a complete run.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in (
        (PREPARE_DECK, render_prepare(p, RESTART_NAME)),
        (SHEAR_DECK, render_shear(p, RESTART_NAME, outputs)),
    ):
        written.append(write_text_atomic(folder / name, text))
    return written
