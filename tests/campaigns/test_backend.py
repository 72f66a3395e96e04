"""The campaigns' execution backend (campaigns/backend.py): every call's result by its index,
in this process or a pool; an error comes back through its future; a caller that stops at an
error does not wait for the calls not yet begun."""

import os
from pathlib import Path

import pytest

from stickslip.campaigns.backend import as_finished, check_backend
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
