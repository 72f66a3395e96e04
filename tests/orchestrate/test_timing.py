"""An MD run's timing attributes: LAMMPS's time and steps, and the load while they ran."""

import math

import pytest

from stickslip.orchestrate.timing import RunTiming


def test_chunks_add_up_and_a_resumed_run_goes_on_from_its_checkpoint():
    timing = RunTiming()
    for steps in (100, 300):
        with timing.chunk(steps):
            pass
    attrs = timing.attrs()
    assert attrs["steps_run"] == 400 and attrs["lammps_run_time_s"] >= 0
    assert 0 <= attrs["load_average_mean"] <= attrs["load_average_max"]
    resumed = RunTiming.resumed(attrs, steps_default=0)
    with resumed.chunk(400):
        pass
    after = resumed.attrs()
    assert after["steps_run"] == 800 and after["load_average_max"] >= attrs["load_average_max"]


def test_a_checkpoint_from_before_the_load_was_sampled_goes_on_with_its_steps():
    """Its steps count; the load is the mean over the steps sampled since."""
    old = RunTiming.resumed({"lammps_run_time_s": 5.0, "steps_run": 1000}, steps_default=0)
    assert math.isnan(old.attrs()["load_average_mean"])
    with old.chunk(10):
        pass
    attrs = old.attrs()
    assert attrs["steps_run"] == 1010 and attrs["lammps_run_time_s"] == pytest.approx(5.0, abs=1)
    assert math.isfinite(attrs["load_average_mean"])
