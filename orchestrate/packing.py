"""Prepared packings, made once and cached by a hash of everything that determines them.

A packing (grains poured and settled, the plate laid on them and settled) depends on the
grains, the box, the plate mass, the contact model, the time step, the seed and the settling
criteria (:meth:`stickslip.orchestrate.parameters.MDParameters.packing_key`), on the preparation
template's text and on the LAMMPS version; not on V0, kappa, the preload or the run length.
So runs at other V0 or kappa reuse it and skip the preparation.

Cache layout: ``<cache>/<hash>/`` holds ``packing.restart`` (the LAMMPS restart file),
``in.prepare`` (the deck that made it, runnable standalone), ``log.prepare`` (its LAMMPS log)
and ``packing.json`` (its parameters and a summary). A packing is made in a temporary folder
and renamed into place when complete, so an interrupted preparation leaves no entry.

The preparation runs in a separate process, with the ``lmp`` executable of the ``lammps`` wheel
(under ``mpirun`` for several ranks), for a reason beyond tidiness: LAMMPS names the fix that
keeps the contact history after a counter of granular pair styles created *in the process*
(``NEIGH_HISTORY_HH0``, ``..HH1``, ...), and a restart file restores the history only into a
fix of the same name. A packing written by a fresh ``lmp`` process (HH0) is therefore restored
by the first granular run of any process, the shearing run that reads it, and by no later one
(:func:`stickslip.orchestrate.shear.run_md` checks this and refuses otherwise).

The key also holds the pair-style variant: LAMMPS restores the contact history from a restart
file only into the same variant of the pair style that wrote it (``gran/hooke/history`` and
``gran/hooke/history/omp`` keep it in differently named fix styles), so runs with OpenMP
threads use a packing prepared with OpenMP threads.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from stickslip.core.validation import ParameterError
from stickslip.orchestrate.decks import PREPARE_DECK, RESTART_NAME, render_prepare, template_digest
from stickslip.orchestrate.engine import LammpsError
from stickslip.orchestrate.lammps_loader import LammpsUnavailable, load_lammps
from stickslip.orchestrate.parameters import WALL_DIAMETER, MDParameters

SUMMARY_NAME = "packing.json"
LOG_NAME = "log.prepare"


@dataclass(frozen=True)
class Packing:
    """A prepared packing in the cache.

    Attributes
    ----------
    folder : Path
        Its cache folder; ``restart`` is the restart file in it.
    key : str
        The hash naming it.
    prepared_now : bool
        True if this call made it, False if it was found in the cache.
    summary : dict
        ``grains_top`` (top of the grains), ``plate_y`` (plate centre) [d_p], ``ke_grain``
        [m_p g d_p], ``ft_sum`` (total tangential contact force [m_p g]), ``wall_time_s``,
        and the packing parameters.
    """

    folder: Path
    key: str
    prepared_now: bool
    summary: dict

    @property
    def restart(self) -> Path:
        return self.folder / RESTART_NAME

    @property
    def layer_depth(self) -> float:
        """Height from the top of the bottom row to the plate's bottom surface [d_p]."""
        return self.summary["plate_y"] - 0.5 * WALL_DIAMETER - WALL_DIAMETER


def default_cache() -> Path:
    """``$XDG_CACHE_HOME/stickslip/md-packings`` (default ``~/.cache/...``)."""
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "stickslip" / "md-packings"


def style_variant(threads: int) -> str:
    """The pair-style variant a run with ``threads`` OpenMP threads uses ("" or "omp")."""
    return "omp" if threads > 1 else ""


def packing_key(p: MDParameters, threads: int = 1) -> str:
    """The cache key of ``p``'s packing, for runs with ``threads`` OpenMP threads."""
    lammps_version = str(getattr(load_lammps(), "__version__", ""))
    return p.packing_hash(extra=template_digest() + lammps_version + style_variant(threads))


def find_packing(p: MDParameters, cache: Path | None = None, threads: int = 1) -> Packing | None:
    """The cached packing for ``p`` (and ``threads``), or None."""
    key = packing_key(p, threads)
    folder = Path(cache or default_cache()) / key
    summary = folder / SUMMARY_NAME
    if summary.exists() and (folder / RESTART_NAME).exists():
        return Packing(folder, key, False, json.loads(summary.read_text()))
    return None


def lmp_executable() -> Path:
    """The ``lmp`` launcher of the ``lammps`` wheel (beside this Python, else on PATH)."""
    beside = Path(sys.executable).parent / "lmp"
    if beside.exists():
        return beside
    found = shutil.which("lmp")
    if found is None:
        raise LammpsUnavailable("no lmp executable beside this Python or on PATH")
    return Path(found)


def preparation_command(deck: Path, restart: Path, log: Path, np: int, threads: int) -> list:
    """The command line that runs the preparation deck."""
    command = [str(lmp_executable()), "-in", str(deck), "-log", str(log), "-screen", "none"]
    command += ["-var", "restart_out", str(restart), "-var", "on_failure", "jump SELF failed"]
    if threads > 1:
        command += ["-sf", "omp", "-pk", "omp", str(threads)]
    if np > 1:
        command = [str(Path(sys.executable).parent / "mpirun"), "-np", str(np), *command]
    return command


def ensure_packing(
    p: MDParameters, cache: Path | None = None, *, np: int = 1, threads: int = 1, announce=None
) -> Packing:
    """The packing for ``p``: from the cache, or prepared now (and then cached).

    Parameters
    ----------
    p : MDParameters
        The run whose packing is wanted.
    cache : Path or None
        Cache folder (default :func:`default_cache`); no whitespace in its path.
    np, threads : int
        MPI ranks and OpenMP threads per rank for the preparation (the packing's key depends
        on whether threads are used, see the module docstring).
    announce : callable or None
        Called with one line of text before a preparation starts.

    Raises
    ------
    LammpsError
        If the preparation fails (its log stays in the temporary folder for reading).
    """
    cache = Path(cache or default_cache()).absolute()
    if any(c.isspace() for c in str(cache)):
        raise ParameterError([f"cache = {str(cache)!r} contains whitespace; LAMMPS cannot read it"])
    found = find_packing(p, cache, threads)
    if found is not None:
        return found
    key = packing_key(p, threads)
    if announce is not None:
        announce(f"preparing the packing {key} ({p.grains} grains) in {cache}")
    work = cache / f".{key}.tmp-{os.getpid()}"
    work.mkdir(parents=True, exist_ok=True)
    deck, log = work / PREPARE_DECK, work / LOG_NAME
    deck.write_text(render_prepare(p, RESTART_NAME))
    start = time.perf_counter()
    command = preparation_command(deck, work / RESTART_NAME, log, np, threads)
    done = subprocess.run(command, cwd=work, capture_output=True, text=True)
    text = log.read_text() if log.exists() else ""
    failed = [
        ln.removeprefix("CHECK FAILED: ")
        for ln in text.splitlines()
        if ln.startswith("CHECK FAILED: ")
    ]
    errors = [ln for ln in (text + done.stdout + done.stderr).splitlines() if "ERROR" in ln]
    if failed or errors or done.returncode != 0 or not (work / RESTART_NAME).exists():
        reason = "; ".join(failed + errors) or f"exit status {done.returncode}"
        raise LammpsError(f"{reason} (see {log})", " ".join(command))
    summary = {
        **_packing_line(text),
        "wall_time_s": time.perf_counter() - start,
        "style_variant": style_variant(threads),
        "lammps_version": str(getattr(load_lammps(), "__version__", "")),
        "parameters": p.packing_key(),
    }
    (work / SUMMARY_NAME).write_text(json.dumps(summary, indent=2))
    folder = cache / key
    try:
        work.rename(folder)
    except OSError:  # made meanwhile by another process: keep that one
        shutil.rmtree(work, ignore_errors=True)
    return Packing(folder, key, True, summary)


def _packing_line(log_text: str) -> dict:
    """The numbers of the deck's final ``PACKING name value ...`` line."""
    lines = [ln for ln in log_text.splitlines() if ln.startswith("PACKING ")]
    words = lines[-1].split()[1:]
    return {name: float(value) for name, value in zip(words[::2], words[1::2], strict=True)}
