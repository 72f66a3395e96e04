"""The few MPI calls the orchestration needs, made through the MPI library LAMMPS uses.

When ``stickslip md --np N`` runs, N Python processes (one per MPI rank) each drive their part
of the same LAMMPS run. Each rank sees only its own contacts and grains, so the per-bin counts
of the order parameter and velocity profiles are summed over ranks with ``MPI_Allreduce``.
The calls go through ``ctypes`` to the ``libmpi.so.12`` that
:mod:`stickslip.orchestrate.lammps_loader`
loads for LAMMPS, so mpi4py is not needed. The handles below are MPICH's (``mpi.h`` of the
``mpich`` wheel); LAMMPS initialises MPI when its first instance is created, and these
functions must only be called after that.
"""

from __future__ import annotations

import ctypes

import numpy as np

from stickslip.orchestrate.lammps_loader import mpi_library

# MPICH's handle values, from its mpi.h (stable across MPICH releases)
MPI_COMM_WORLD = 0x44000000
MPI_DOUBLE = 0x4C00080B
MPI_MAX = 0x58000001
MPI_SUM = 0x58000003


def _lib() -> ctypes.CDLL:
    lib = mpi_library()
    if lib is None:
        raise RuntimeError("no MPI library: the mpich wheel is not installed")
    return lib


def _initialized() -> bool:
    flag = ctypes.c_int(0)
    _lib().MPI_Initialized(ctypes.byref(flag))
    return bool(flag.value)


def rank() -> int:
    """This process's rank in MPI_COMM_WORLD (0 when MPI is not initialised)."""
    if mpi_library() is None or not _initialized():
        return 0
    value = ctypes.c_int(0)
    _lib().MPI_Comm_rank(MPI_COMM_WORLD, ctypes.byref(value))
    return value.value


def size() -> int:
    """Number of ranks in MPI_COMM_WORLD (1 when MPI is not initialised)."""
    if mpi_library() is None or not _initialized():
        return 1
    value = ctypes.c_int(0)
    _lib().MPI_Comm_size(MPI_COMM_WORLD, ctypes.byref(value))
    return value.value


def allreduce_sum(values: np.ndarray) -> np.ndarray:
    """Element-wise sum of ``values`` over all ranks (a copy; float64)."""
    return _allreduce(values, MPI_SUM)


def allreduce_max(values: np.ndarray) -> np.ndarray:
    """Element-wise maximum of ``values`` over all ranks (a copy; float64)."""
    return _allreduce(values, MPI_MAX)


def _allreduce(values: np.ndarray, op: int) -> np.ndarray:
    send = np.ascontiguousarray(values, dtype=np.float64)
    if size() == 1:
        return send.copy()
    recv = np.empty_like(send)
    err = _lib().MPI_Allreduce(
        send.ctypes.data_as(ctypes.c_void_p),
        recv.ctypes.data_as(ctypes.c_void_p),
        ctypes.c_int(send.size),
        ctypes.c_int(MPI_DOUBLE),
        ctypes.c_int(op),
        ctypes.c_int(MPI_COMM_WORLD),
    )
    if err != 0:
        raise RuntimeError(f"MPI_Allreduce failed with error code {err}")
    return recv


def barrier() -> None:
    """Wait until every rank gets here (nothing to do on one rank)."""
    if size() > 1:
        _lib().MPI_Barrier(ctypes.c_int(MPI_COMM_WORLD))


def finalize() -> None:
    """End MPI on this rank, if LAMMPS started it and it is not ended yet.

    A rank that exits without MPI_Finalize is taken by MPICH's launcher for a failure, and
    the other ranks are killed: rank 0 could be killed while it writes the run file.
    """
    if mpi_library() is None or not _initialized():
        return
    done = ctypes.c_int(0)
    _lib().MPI_Finalized(ctypes.byref(done))
    if not done.value:
        _lib().MPI_Finalize()
