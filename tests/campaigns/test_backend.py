"""The campaigns' execution backend (campaigns/backend.py): every call's result by its index,
in this process or a pool; an error comes back through its future; a caller that stops at an
error does not wait for the calls not yet begun; a call's reports reach the caller, in order,
before the call is yielded; chains of calls, each continuing from the one before."""

import os
import threading
from pathlib import Path

import pytest

from stickslip.campaigns.backend import as_finished, check_backend, run_chains
from stickslip.core.validation import ParameterError


def square(x: int) -> int:
    return x * x


def fail_first(folder: str, i: int) -> int:
    Path(folder, f"call-{i}").touch()
    if i == 0:
        raise ValueError("the first call fails")
    os.sched_yield()
    return i


@pytest.mark.parametrize("jobs", [1, 2])
def test_every_call_comes_back_by_its_index(jobs):
    work = [(k,) for k in range(7)]
    found = {i: f.result() for i, f in as_finished(square, work, jobs=jobs)}
    assert found == {k: k * k for k in range(7)}


def test_an_error_comes_back_and_the_calls_not_begun_are_dropped(tmp_path):
    work = [(str(tmp_path), i) for i in range(200)]
    with pytest.raises(ValueError, match="first call fails"):
        for _, future in as_finished(fail_first, work, jobs=2):
            future.result()
    assert len(list(tmp_path.iterdir())) < 200  # not every call ran before the error came back


def test_backend_options_that_do_not_fit_are_refused_together():
    with pytest.raises(ParameterError) as err:
        check_backend(0, "local", 0)
    assert len(err.value.problems) == 3


def chatty(n: int, report) -> int:
    for k in range(n):
        report(f"{n}: {k}")
    return n


@pytest.mark.parametrize("jobs", [1, 2])
def test_every_report_arrives_in_order_before_its_call_is_yielded(jobs):
    counts = (3, 0, 5, 1, 4, 2)
    heard: dict[int, list[str]] = {i: [] for i in range(len(counts))}
    threads = set()

    def on_message(i: int, message: str) -> None:
        heard[i].append(message)
        threads.add(threading.get_ident())

    finished = as_finished(chatty, [(n,) for n in counts], jobs=jobs, on_message=on_message)
    for i, future in finished:
        assert future.result() == counts[i]
        assert heard[i] == [f"{counts[i]}: {k}" for k in range(counts[i])]
    assert threads == {threading.get_ident()}  # every message handed over in the caller's thread


def test_reports_are_refused_on_a_cluster():
    with pytest.raises(ParameterError, match="cannot report as they run"):
        next(as_finished(chatty, [(1,)], scheduler="local", on_message=print))


def step(label: str, x: int, previous: tuple | None) -> tuple:
    """The labels so far and the running sum."""
    labels, total = previous or ((), 0)
    if x < 0:
        raise ValueError(f"{label} is negative")
    return (*labels, label), total + x


@pytest.mark.parametrize("jobs", [1, 2])
def test_chains_continue_from_the_call_before_and_show_each_call(jobs):
    chains = [[("a", 1), ("b", 2), ("c", 3)], [], [("d", 10)], [("e", 5), ("f", 6)]]
    shown, opened = [], []
    results = run_chains(
        step,
        chains,
        jobs=jobs,
        on_link=lambda chain, link, result: shown.append((chain, link, result)),
        on_open=opened.append,
    )
    assert opened == [None]  # a local backend, opened once before any call
    assert results == [
        [(("a",), 1), (("a", "b"), 3), (("a", "b", "c"), 6)],
        [],
        [(("d",), 10)],
        [(("e",), 5), (("e", "f"), 11)],
    ]
    for chain, found in enumerate(results):  # each call shown once, a chain's in its order
        assert [(link, r) for c, link, r in shown if c == chain] == list(enumerate(found))
    assert len(shown) == 6


@pytest.mark.parametrize("jobs", [1, 2])
def test_an_error_in_a_chain_is_raised(jobs):
    with pytest.raises(ValueError, match="y is negative"):
        run_chains(step, [[("x", 1), ("y", -1), ("z", 1)], [("w", 2)]], jobs=jobs)
