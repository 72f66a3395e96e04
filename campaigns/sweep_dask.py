"""V0 sweeps on a Dask distributed cluster (``stickslip sweep --scheduler``), and the
connection to one (:func:`connect`) through which the campaigns' backend
(:mod:`stickslip.campaigns.backend`) reaches every cluster.

Every point of a sweep is one task (:func:`stickslip.campaigns.backend.run_chains`); each
point's task depends on the task of the point before it in its chain, whose result
(:class:`stickslip.campaigns.sweep.PointResult`: the table row, the point's key and its
final state, a few numbers) is all that travels between workers. Points of one chain thus
run in order, chains run side by side, and a worker lost mid-sweep costs only the point it
was running: the scheduler runs that point again elsewhere, and a finished point whose
result was lost with the worker is recomputed by reading its run file, never by running
the model again (:func:`stickslip.campaigns.sweep.run_point` reuses any complete
``points/KEY.h5``).

What goes where: the client sends the sweep's specification and each point's place in its
chain; workers run the model and write ``DIR/points/KEY.h5`` atomically themselves, so
``DIR`` must be on a filesystem that every worker sees at the same path; the rows come back
to the client, which alone writes ``DIR/sweep.csv``.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from stickslip.core.validation import ParameterError

CONNECT_TIMEOUT_S = 20
LOCAL = "local"  # scheduler value that starts a Dask cluster on this machine


@contextmanager
def connect(scheduler: str, workers: int | None = None) -> Iterator:
    """A ``distributed.Client`` of the cluster at ``scheduler``, closed on exit.

    ``scheduler = "local"`` starts a cluster on this machine of ``workers`` single-threaded
    processes (default: one per core) and shuts it down on exit.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ParameterError(
            [
                f"scheduler = {scheduler!r} needs dask.distributed: "
                "pip install 'stickslip[cluster]', or leave --scheduler out for the process pool"
            ]
        ) from None
    if scheduler == LOCAL:
        with (
            LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                worker_dashboard_address=None,
            ) as cluster,
            Client(cluster) as client,
        ):
            yield client
        return
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, ValueError, TypeError) as err:
        raise ParameterError(
            [f"scheduler = {scheduler!r} cannot be reached ({err}); give 'local' or HOST:PORT"]
        ) from None
    with client:
        yield client
