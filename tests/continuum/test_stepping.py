"""Landing a step on a switch (continuum/stepping.py)."""

import math

import pytest

from stickslip.continuum.stepping import LANDED, StepFailure, land_on_switch


def _landing(switch, calls):
    def retake(theta):
        calls.append(theta)
        return theta  # the "state" is the step fraction itself

    return land_on_switch(retake, switch, switch(0.0), 1.0, switch(1.0), h=1.0)


@pytest.mark.parametrize("rate, retakes", [(0.1, 6), (2.0, 12), (5.0, 16)])
def test_lands_just_past_a_curved_switch_in_few_retakes(rate, retakes):
    """g = exp(rate theta) - c is convex: plain regula falsi keeps one end and creeps in
    from the other side; the landing must end past the switch, within LANDED of it, in few
    retakes."""
    c = math.exp(0.37 * rate)

    def switch(theta):
        return math.exp(rate * theta) - c

    calls = []
    y, theta = _landing(switch, calls)
    assert y == theta
    assert switch(theta) > 0  # past the switch, as the step must end
    assert abs(switch(theta)) <= LANDED * max(1.0, abs(switch(0.0)))
    assert len(calls) <= retakes, calls


def test_a_switch_that_cannot_be_reached_raises():
    """Every retake past a small fraction fails: no landing, a StepFailure (the integrator
    then retries the whole step shorter)."""

    def retake(theta):
        raise StepFailure("no solution")

    with pytest.raises(StepFailure):
        land_on_switch(retake, lambda y: y - 0.5, -0.5, 1.0, 0.5, h=1.0)
