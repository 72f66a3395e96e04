"""One LAMMPS instance in this process: start it, feed it decks and commands, read results.

LAMMPS errors come back as :class:`LammpsError`, which carries LAMMPS's own message (and the
command or deck that caused it). OpenMP threads are switched on with LAMMPS's ``-sf omp -pk
omp N`` command-line flags; MPI ranks are the processes this one was started among (see
:mod:`stickslip.cli.md`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stickslip.orchestrate.lammps_loader import load_lammps


class LammpsError(RuntimeError):
    """LAMMPS reported an error; ``str(err)`` is its message, ``err.command`` what ran."""

    def __init__(self, message: str, command: str):
        self.lammps_message = message
        self.command = command
        super().__init__(f"LAMMPS: {message} (while running: {command})")


class Engine:
    """A LAMMPS instance (use as a context manager, or call :meth:`close`).

    Parameters
    ----------
    threads : int
        OpenMP threads per MPI rank (1: the plain styles, no OPENMP suffix).
    log : str or Path or None
        LAMMPS log file (None: no log).
    """

    def __init__(self, threads: int = 1, log: str | Path | None = None):
        lammps = load_lammps()
        args = ["-screen", "none", "-nocite", "-log", "none" if log is None else str(log)]
        if threads > 1:
            args += ["-sf", "omp", "-pk", "omp", str(threads)]
        self._lammps_module = lammps
        self.lmp = lammps.lammps(cmdargs=args)
        self.threads = threads
        self._columns: set[str] = set()  # vector-style variables fix_array has defined

    # ------------------------------------------------------------ input
    def command(self, text: str) -> None:
        """Run one LAMMPS command."""
        try:
            self.lmp.command(text)
        except Exception as err:  # the lammps module raises bare Exception
            raise LammpsError(str(err).strip(), text) from None

    def file(self, path: str | Path) -> None:
        """Run a deck file (``jump SELF`` loops work, as with ``lmp -in``)."""
        try:
            self.lmp.file(str(path))
        except Exception as err:
            raise LammpsError(str(err).strip(), f"deck {path}") from None

    # ------------------------------------------------------------ output
    @property
    def version(self) -> int:
        """LAMMPS version as an integer date, e.g. 20250722."""
        return int(self.lmp.version())

    @property
    def step(self) -> int:
        """Current time step number."""
        return int(self.lmp.extract_global("ntimestep"))

    def variable(self, name: str) -> float:
        """Value of an equal-style variable."""
        return float(self.lmp.extract_variable(name))

    def global_scalar(self, compute_id: str) -> float:
        """A compute's global scalar on the current step (LAMMPS's library computes it if
        nothing has on this step)."""
        lammps = self._lammps_module
        return float(
            self.lmp.extract_compute(compute_id, lammps.LMP_STYLE_GLOBAL, lammps.LMP_TYPE_SCALAR)
        )

    def fix_array(self, fix_id: str, rows: int, cols: int) -> np.ndarray:
        """The first ``rows`` rows of a fix's global array (e.g. ``fix vector``), as of the
        first reading on the current step.

        LAMMPS's library hands out a fix's global array one element per call; each column is
        read instead, in one call, through a vector-style variable on it (``f_ID[j]``, defined
        on the first reading; LAMMPS evaluates such a variable once per time step).
        """
        lammps = self._lammps_module
        out = np.empty((rows, cols))
        for j in range(cols):
            name = f"stickslip_{fix_id}_{j + 1}"
            if name not in self._columns:
                self.command(f"variable {name} vector f_{fix_id}[{j + 1}]")
                self._columns.add(name)
            column = self.lmp.extract_variable(name, None, lammps.LMP_VAR_VECTOR)
            if column is None or len(column) < rows:
                raise LammpsError(
                    f"fix {fix_id} has {0 if column is None else len(column)} rows, "
                    f"{rows} were asked for",
                    f"variable {name}",
                )
            out[:, j] = column[:rows]
        return out

    def local_array(self, compute_id: str, cols: int) -> np.ndarray:
        """A local compute's array on this rank (a copy; shape (rows, cols), maybe 0 rows).

        LAMMPS's library computes it if nothing has on the current step (an output, or an
        earlier call).
        """
        lammps = self._lammps_module
        data = self.lmp.numpy.extract_compute(
            compute_id, lammps.LMP_STYLE_LOCAL, lammps.LMP_TYPE_ARRAY
        )
        if data is None:
            return np.empty((0, cols))
        return np.array(data, dtype=float).reshape(-1, cols)

    def atoms(self, name: str, ghosts: bool = False) -> np.ndarray:
        """A per-atom property of this rank's atoms (a copy), with ghost atoms if asked."""
        n = int(self.lmp.extract_global("nlocal"))
        if ghosts:
            n += int(self.lmp.extract_global("nghost"))
        data = self.lmp.numpy.extract_atom(name, nelem=n)
        return np.array(data[:n])

    # ------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Free the LAMMPS instance."""
        if self.lmp is not None:
            self.lmp.close()
            self.lmp = None

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
