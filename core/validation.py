"""Parameter checks shared by every entry point.

Each check returns a one-line problem description (or ``None``), so that a caller can
collect every problem of a parameter set and report them together, before any work starts.
"""

from __future__ import annotations

import math
from collections.abc import Iterable


class ParameterError(ValueError):
    """Raised when parameters are out of their valid range; one line per problem."""

    def __init__(self, problems: Iterable[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


def in_range(
    name: str,
    value: float,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> str | None:
    """Describe the problem if ``value`` lies outside ``[low, high]`` (open where asked).

    Returns
    -------
    str or None
        ``"<name> = <value> is outside the valid range <range>"`` or ``None`` if valid.
    """
    lo = "(" if low_open else "["
    hi = ")" if high_open else "]"
    text_range = f"{lo}{'-inf' if low is None else low:g}, {'inf' if high is None else high:g}{hi}"
    try:
        v = float(value)
    except (TypeError, ValueError):
        return f"{name} = {value!r} is not a number; valid range {text_range}"
    bad = math.isnan(v)
    if low is not None:
        bad |= v <= low if low_open else v < low
    if high is not None:
        bad |= v >= high if high_open else v > high
    if bad:
        return f"{name} = {value!r} is outside the valid range {text_range}"
    return None


def positive(name: str, value: float) -> str | None:
    """Problem text if ``value`` is not a finite number > 0."""
    return in_range(name, value, 0.0, math.inf, low_open=True, high_open=True)


def non_negative(name: str, value: float) -> str | None:
    """Problem text if ``value`` is not a finite number >= 0."""
    return in_range(name, value, 0.0, math.inf, high_open=True)


def one_of(name: str, value: object, choices: Iterable[object]) -> str | None:
    """Problem text if ``value`` is not one of ``choices``."""
    choices = list(choices)
    if value not in choices:
        return f"{name} = {value!r} is not one of {', '.join(map(str, choices))}"
    return None


def raise_problems(problems: Iterable[str | None]) -> None:
    """Raise :class:`ParameterError` listing every non-empty problem, if any."""
    found = [p for p in problems if p]
    if found:
        raise ParameterError(found)
