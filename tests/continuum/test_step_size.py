"""The step-size controller of both integrators (continuum/stepping.py)."""

import math

import pytest

from stickslip.continuum.bdf2 import integrate
from stickslip.continuum.plate import STICK
from stickslip.continuum.reduced_steps import LINEAR, integrate_reduced
from stickslip.continuum.stepping import (
    GROWTH_CAP,
    RETRY,
    SAFETY,
    SHRINK_LIMIT,
    SMALLEST_STEP,
    StepControl,
    StepFailure,
    StepSizeController,
)

CONTROL = StepControl(rtol=1e-4, h_max=50.0, h_restart=1e-2)


@pytest.mark.parametrize("err, power", [(2.0, 3), (1.5, 4), (5.0, 2)])
def test_an_error_above_the_tolerance_rejects_and_shrinks_by_the_safety_rule(err, power):
    accepted, h = StepSizeController(CONTROL).judge(0.1, err, power, 2)
    assert not accepted
    assert h == pytest.approx(0.1 * SAFETY * err ** (-1.0 / power), rel=1e-14)
    assert h < 0.1


@pytest.mark.parametrize("err", [1e3, math.inf, math.nan])
def test_a_huge_error_shrinks_by_the_shrink_limit_only(err):
    accepted, h = StepSizeController(CONTROL).judge(0.1, err, 3, 2)
    assert not accepted
    assert h == pytest.approx(0.1 * SHRINK_LIMIT, rel=1e-14)


@pytest.mark.parametrize("order", [2, 3])
@pytest.mark.parametrize("err", [1e-12, 0.0, None])
def test_a_tiny_error_grows_by_the_growth_cap_at_most(order, err):
    accepted, h = StepSizeController(CONTROL).judge(0.1, err, 3, order)
    assert accepted
    assert h == pytest.approx(0.1 * GROWTH_CAP[order], rel=1e-14)


def test_the_next_step_follows_the_error_between_the_limits():
    accepted, h = StepSizeController(CONTROL).judge(0.1, 0.5, 3, 2)
    assert accepted and h == pytest.approx(0.1 * SAFETY * 2 ** (1 / 3), rel=1e-14)
    accepted, h = StepSizeController(CONTROL).judge(0.1, 1.0, 3, 2)  # at the tolerance
    assert accepted and h == pytest.approx(0.1 * SAFETY, rel=1e-14)


def test_no_step_beyond_h_max():
    accepted, h = StepSizeController(CONTROL).judge(40.0, 1e-9, 3, 2)
    assert accepted and h == CONTROL.h_max


def test_no_growth_right_after_a_rejection_or_a_failure():
    controller = StepSizeController(CONTROL)
    _, h = controller.judge(0.1, 4.0, 3, 2)
    accepted, h_next = controller.judge(h, 1e-9, 3, 2)
    assert accepted and h_next == h  # capped at 1
    accepted, h_next = controller.judge(h, 1e-9, 3, 2)
    assert accepted and h_next == pytest.approx(GROWTH_CAP[2] * h, rel=1e-14)
    h = controller.retry(h, 1.0, StepFailure("no convergence"))
    assert h == pytest.approx(RETRY * h_next / GROWTH_CAP[2], rel=1e-14)
    assert controller.judge(h, 1e-9, 3, 2) == (True, h)


def test_fixed_steps_accept_every_step_and_return_to_dt():
    controller = StepSizeController(StepControl(dt=0.05))
    assert controller.restart() == 0.05
    assert controller.judge(0.05, None, 3, 2) == (True, 0.05)
    h = controller.retry(0.05, 0.0, StepFailure("no convergence"))
    assert h == pytest.approx(RETRY * 0.05)
    assert controller.judge(h, None, 3, 2) == (True, 0.05)


def test_a_failure_below_the_smallest_step_is_raised():
    controller = StepSizeController(CONTROL)
    failure = StepFailure("no convergence")
    assert controller.retry(2e-12, 1.0, failure) == pytest.approx(RETRY * 2e-12)
    with pytest.raises(StepFailure) as raised:
        controller.retry(0.5e-12, 1.0, failure)
    assert raised.value is failure
    with pytest.raises(StepFailure):  # relative to |t| past 1
        controller.retry(0.5e-9, 1e3, failure)


class _FailingSystem:
    """A system of bdf2.integrate whose every solve fails."""

    def __init__(self):
        self.tried = []

    def solve(self, h, beta, history, guess, mode, forcing):
        self.tried.append(h)
        raise StepFailure("Newton did not converge")

    def switch_values(self, y, mode):
        return (1.0,)

    def error_observables(self, y, mode):
        return (y,), (1.0,)

    def max_step(self, mode):
        return math.inf


def test_the_pde_integrator_retries_shorter_down_to_the_smallest_step_then_fails():
    system = _FailingSystem()
    with pytest.raises(StepFailure, match="Newton did not converge"):
        integrate(system, 0.0, 0, 0.0, 1.0, CONTROL, record=lambda t, y, mode: None)
    h = system.tried
    assert h[0] == CONTROL.h_restart
    assert all(b == pytest.approx(RETRY * a) for a, b in zip(h, h[1:], strict=False))
    assert h[-1] < SMALLEST_STEP <= h[-2]


class _DivergingModel:
    """A reduced model whose every Newton solve fails (its constants are NaN)."""

    step_constants = (math.nan,) * 11
    xi_c = 1e-2

    def depth(self, z, regime):
        return math.exp(z)


def test_the_reduced_integrator_fails_once_below_the_smallest_step():
    with pytest.raises(StepFailure, match="Newton did not converge"):
        integrate_reduced(
            _DivergingModel(), (0.0, 0.0, 0.0, 0.0), (STICK, LINEAR), 0.0, 1.0, CONTROL
        )
