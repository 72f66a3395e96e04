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

:func:`check_backend` refuses options that do not fit together, one line each, and
:func:`stickslip.cli.options.add_backend` declares them on the command line once.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed

from stickslip.campaigns.sweep_dask import LOCAL, connect
from stickslip.core.validation import in_range, raise_problems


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


def as_finished(
    function: Callable,
    work: Sequence[tuple],
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
) -> Iterator[tuple[int, Future]]:
    """``(index, future)`` of each call ``function(*work[index])`` as it finishes (module
    docstring); the backend is open while the iteration runs."""
    check_backend(jobs, scheduler, workers)
    if not work:
        return
    if scheduler is not None:
        from distributed import as_completed as finished

        with connect(scheduler, workers) as client:
            futures = [client.submit(function, *args, pure=False) for args in work]
            index = {f.key: i for i, f in enumerate(futures)}
            for future in finished(futures):
                yield index[future.key], future
        return
    jobs = min(jobs or os.cpu_count() or 1, len(work))
    if jobs == 1:
        for i, args in enumerate(work):
            yield i, _here(function, args)
        return
    pool = ProcessPoolExecutor(max_workers=jobs)
    try:
        futures = {pool.submit(function, *args): i for i, args in enumerate(work)}
        for future in as_completed(futures):
            yield futures[future], future
    finally:  # a caller that stops early (an error) does not wait for the calls not begun
        pool.shutdown(wait=True, cancel_futures=True)
