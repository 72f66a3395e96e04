"""Loading the LAMMPS Python module from the PyPI wheel, with its MPI library.

The ``lammps`` wheel links ``liblammps.so`` against ``libmpi.so.12``, which the ``mpich`` wheel
installs into ``<venv>/lib/``, a folder the dynamic loader does not search: a plain
``import lammps; lammps.lammps()`` fails with "libmpi.so.12: cannot open shared object file".
Setting ``LD_LIBRARY_PATH`` inside a running process does not help, because the loader reads
it only at process start. :func:`load_lammps` instead loads that library itself, by its full
path (found through the ``mpich`` distribution's file list), with ``RTLD_GLOBAL`` so that its
symbols serve ``liblammps.so`` when that is loaded next. No user sets an environment variable.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
from functools import cache
from pathlib import Path
from types import ModuleType

MPI_SONAME = "libmpi.so.12"


class LammpsUnavailable(RuntimeError):
    """The LAMMPS Python module (or its MPI library) cannot be loaded; the message says why."""


def mpi_library_path() -> Path | None:
    """Path of ``libmpi.so.12`` from the installed ``mpich`` wheel, or None without it."""
    try:
        files = importlib.metadata.files("mpich") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for entry in files:
        if entry.name == MPI_SONAME:
            path = Path(entry.locate()).resolve()
            if path.exists():
                return path
    return None


@cache
def mpi_library() -> ctypes.CDLL | None:
    """The MPI library loaded with RTLD_GLOBAL (once per process), or None if not installed."""
    path = mpi_library_path()
    if path is None:
        return None
    return ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)


@cache
def load_lammps() -> ModuleType:
    """Import and return the ``lammps`` module, loading its MPI library first.

    Raises
    ------
    LammpsUnavailable
        If the module is not installed or its shared library cannot be loaded.
    """
    mpi_library()
    try:
        import lammps
    except ImportError as err:
        raise LammpsUnavailable(
            f"the LAMMPS Python module is not installed ({err}); install the md extra: "
            "pip install 'stickslip[md]'"
        ) from None
    try:
        probe = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    except OSError as err:
        raise LammpsUnavailable(f"liblammps cannot be loaded: {err}") from None
    probe.close()
    return lammps
