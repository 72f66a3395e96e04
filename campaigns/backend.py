"""One way to fan out: the calls of a campaign in a local process pool or on a Dask cluster,
their results as they finish.

:func:`as_finished` calls ``function(*args)`` for every ``args`` of a list and yields
``(index, future)`` in the order the calls finish, where ``future.result()`` returns the
call's value or raises its exception, whichever backend ran it:

* ``jobs`` (default: the cores) processes of a :class:`concurrent.futures.ProcessPoolExecutor`
  (one job: the calls run here, one after the other, without a pool);
* ``scheduler``: a Dask cluster (:func:`stickslip.campaigns.sweep_dask.connect`), ``"local"``
  (started here with ``workers`` processes) or a running scheduler's address, whose workers
  see the campaign's folders at the same paths.

Reports: with ``on_message``, a running call sends word back. It is called as
``function(*args, report)``, and each ``report(message)`` (any picklable object) calls
``on_message(index, message)`` here, in the caller's thread, in the order that call sent
them; every message of a call has arrived before its ``(index, future)`` is yielded. With one
job ``report`` calls ``on_message`` at once; from the pool the messages come through a
:class:`multiprocessing.Manager` queue, read whenever a call finishes and at least every
:data:`REPORT_POLL_S` seconds. On a cluster the calls do not report (their messages would
go through the scheduler): give each step a task of its own instead, as :func:`run_chains`
does.

:func:`run_chains` runs chains of dependent calls: the calls of a chain in order, each
``function(*args, previous)`` with the result of the call before it (None for the first),
the chains side by side; ``on_link(chain, link, result)`` is called here as each call
finishes, and the results come back by chain. Locally a chain is one call that reports
each of its results; on a cluster each call is a task that depends on the one before, so a
worker lost mid-chain costs only the call it was running, and only the results travel
between workers. ``on_open(where)`` is called once the backend is open, before any call
starts: ``where`` is None locally, and on a cluster says where the calls go (its address,
workers and dashboard).

:func:`check_backend` refuses options that do not fit together, one line each, and
:func:`stickslip.cli.options.add_backend` declares them on the command line once.
"""

from __future__ import annotations

import importlib.util
import multiprocessing
import os
import queue
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, as_completed, wait
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial

from stickslip.campaigns.sweep_dask import LOCAL, connect
from stickslip.core.validation import ParameterError, in_range, raise_problems

REPORT_POLL_S = 0.5
"""The longest a pool call's message waits here before ``on_message`` gets it [s]."""


def check_backend(jobs: int | None, scheduler: str | None, workers: int | None) -> None:
    """Raise :class:`ParameterError` unless the backend options fit together."""
    problems = [
        None if jobs is None else in_range("jobs", jobs, 1, 4096),
        None if workers is None else in_range("workers", workers, 1, 4096),
    ]
    if scheduler is not None and jobs is not None:
        problems.append(
            f"jobs = {jobs} sets the local process pool; with scheduler = {scheduler!r} the "
            "cluster's workers run the points (--workers N with --scheduler local)"
        )
    if workers is not None and scheduler != LOCAL:
        problems.append(
            f"workers = {workers} applies only to scheduler = {LOCAL!r} (a cluster started "
            "with dask scheduler / dask worker brings its own workers; the process pool "
            "takes --jobs)"
        )
    if scheduler is not None and not scheduler.strip():
        problems.append(f"scheduler = {scheduler!r} is empty; give {LOCAL!r} or HOST:PORT")
    raise_problems(problems)


def _here(function: Callable, args: tuple) -> Future:
    """The call run in this process, as a finished future."""
    done: Future = Future()
    try:
        done.set_result(function(*args))
    except Exception as err:  # handed to the caller through future.result()
        done.set_exception(err)
    return done


@dataclass(frozen=True)
class _Report:
    """The ``report`` of call ``index`` in the pool: puts ``(index, message)`` on ``inbox``
    (a Manager queue, which travels to the worker with it)."""

    inbox: object
    index: int

    def __call__(self, message: object) -> None:
        self.inbox.put((self.index, message))


def as_finished(
    function: Callable,
    work: Sequence[tuple],
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    on_message: Callable[[int, object], None] | None = None,
) -> Iterator[tuple[int, Future]]:
    """``(index, future)`` of each call ``function(*work[index])`` as it finishes (module
    docstring); with ``on_message`` each call is given its ``report`` as a last argument.
    The backend is open while the iteration runs."""
    check_backend(jobs, scheduler, workers)
    if scheduler is not None and on_message is not None:
        raise ParameterError(
            [
                f"scheduler = {scheduler!r}: calls on a cluster cannot report as they run; "
                "leave --scheduler out for the process pool"
            ]
        )
    if not work:
        return
    if scheduler is not None:
        yield from _on_cluster(function, work, scheduler, workers)
        return
    jobs = min(jobs or os.cpu_count() or 1, len(work))
    if jobs == 1:
        for i, args in enumerate(work):
            report = () if on_message is None else (partial(on_message, i),)
            yield i, _here(function, (*args, *report))
        return
    if on_message is None:
        yield from _in_pool(function, work, jobs)
    else:
        yield from _in_pool_reporting(function, work, jobs, on_message)


def _on_cluster(
    function: Callable, work: Sequence[tuple], scheduler: str, workers: int | None
) -> Iterator[tuple[int, Future]]:
    """:func:`as_finished` on a Dask cluster: a task per call."""
    from distributed import as_completed as finished

    with connect(scheduler, workers) as client:
        futures = [client.submit(function, *args, pure=False) for args in work]
        index = {f.key: i for i, f in enumerate(futures)}
        for future in finished(futures):
            yield index[future.key], future


@contextmanager
def _pool(jobs: int) -> Iterator[ProcessPoolExecutor]:
    """A process pool; a caller that stops early (an error) does not wait for the calls
    not begun."""
    pool = ProcessPoolExecutor(max_workers=jobs)
    try:
        yield pool
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _in_pool(function: Callable, work: Sequence[tuple], jobs: int) -> Iterator[tuple[int, Future]]:
    """:func:`as_finished` in a pool of ``jobs`` processes."""
    with _pool(jobs) as pool:
        futures = {pool.submit(function, *args): i for i, args in enumerate(work)}
        for future in as_completed(futures):
            yield futures[future], future


def _in_pool_reporting(
    function: Callable,
    work: Sequence[tuple],
    jobs: int,
    on_message: Callable[[int, object], None],
) -> Iterator[tuple[int, Future]]:
    """:func:`_in_pool` with each call's ``report`` through a Manager queue, read as calls
    finish and every :data:`REPORT_POLL_S` (a report is on the queue before its call
    returns, so a finished call's messages are all read before it is yielded). The pool
    closes before the Manager: calls still running when the caller stops can report."""
    with multiprocessing.Manager() as manager, _pool(jobs) as pool:
        inbox = manager.Queue()
        futures = {
            pool.submit(function, *args, _Report(inbox, i)): i for i, args in enumerate(work)
        }
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=REPORT_POLL_S, return_when=FIRST_COMPLETED)
            _deliver(inbox, on_message)
            for future in done:
                yield futures[future], future


def _deliver(inbox, on_message: Callable[[int, object], None]) -> None:
    """Hand every message waiting in ``inbox`` to ``on_message``, in the order sent."""
    while True:
        try:
            index, message = inbox.get_nowait()
        except queue.Empty:
            return
        on_message(index, message)


def _ignore(*args) -> None:
    """No callback."""


def run_chains(
    function: Callable,
    chains: Sequence[Sequence[tuple]],
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    on_link: Callable[[int, int, object], None] = _ignore,
    on_open: Callable[[str | None], None] = _ignore,
) -> list[list]:
    """``results[chain][link]`` of ``function(*chains[chain][link], previous)``, the calls of
    each chain in order, each ``previous`` the result of the call before it (module
    docstring); the first error of a call is raised here."""
    check_backend(jobs, scheduler, workers)
    if scheduler is not None:
        with connect(scheduler, workers) as client:
            return _chains_on_cluster(client, function, chains, on_link, on_open)
    on_open(None)
    results: list[list] = [[None] * len(links) for links in chains]

    def arrived(chain: int, message: tuple[int, object]) -> None:
        link, result = message
        results[chain][link] = result
        on_link(chain, link, result)

    work = [(function, links) for links in chains]
    for _, future in as_finished(_chain, work, jobs=jobs, on_message=arrived):
        future.result()
    return results


def _chain(function: Callable, links: Sequence[tuple], report: Callable[[object], None]) -> None:
    """The calls of one chain in order, each continuing from the one before; reports each
    ``(link, result)``."""
    previous = None
    for link, args in enumerate(links):
        previous = function(*args, previous)
        report((link, previous))


def _chains_on_cluster(
    client,
    function: Callable,
    chains: Sequence[Sequence[tuple]],
    on_link: Callable[[int, int, object], None],
    on_open: Callable[[str | None], None],
) -> list[list]:
    """:func:`run_chains` on ``client``'s cluster: a task per call, each given the future
    of the one before (the scheduler hands its result over)."""
    from distributed import as_completed as finished

    on_open(_cluster_place(client))
    tag = uuid.uuid4().hex[:8]
    name = getattr(function, "__name__", "call")
    futures, place = [], {}  # the tasks, and (chain, link) of each by its key
    for chain, links in enumerate(chains):
        previous = None
        for link, args in enumerate(links):
            previous = client.submit(function, *args, previous, key=f"{name}-{tag}-{chain}-{link}")
            futures.append(previous)
            place[previous.key] = (chain, link)
    results: list[list] = [[None] * len(links) for links in chains]
    for future in finished(futures):
        chain, link = place[future.key]
        results[chain][link] = future.result()
        on_link(chain, link, results[chain][link])
    return results


def _cluster_place(client) -> str:
    """Where a cluster's calls go: its address, workers and (with bokeh) dashboard."""
    n_workers = len(client.nthreads())
    where = f"{n_workers} workers" if n_workers else "no workers yet: the tasks wait for some"
    dashboard = f", dashboard {client.dashboard_link}" if importlib.util.find_spec("bokeh") else ""
    return f"on {client.scheduler.address} ({where}{dashboard})"
