"""What an MD run's time cost, and how busy the machine was while it ran.

:class:`RunTiming` adds up LAMMPS's own time over a run's chunks and samples the machine's
one-minute load average after each (weighted by the chunk's steps), so that every recorded
MD cost says how many processes shared the cores: a load near the number of cores means the
run had a core to itself; above it, it shared one. The run file's attributes
(:meth:`RunTiming.attrs`): ``lammps_run_time_s``, ``steps_run``, ``steps_per_second``,
``load_average_mean``, ``load_average_max`` and ``cores``. A resumed run goes on from those
of its checkpoint.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass


@dataclass
class RunTiming:
    """LAMMPS's time [s] and steps over a run, and the load average while it ran."""

    run_time: float = 0.0
    steps_run: int = 0
    load_steps: float = 0.0  # sum over the chunks of load average x steps
    steps_loaded: int = 0  # the steps whose load was sampled
    load_max: float = 0.0

    @classmethod
    def resumed(cls, attrs: Mapping, steps_default: int) -> RunTiming:
        """The timing of a checkpoint's attributes, to go on from (a checkpoint written
        before the load was sampled goes on with its time and steps only)."""
        steps = int(attrs.get("steps_run", steps_default))
        mean = float(attrs.get("load_average_mean", math.nan))
        sampled = steps if math.isfinite(mean) else 0
        return cls(
            run_time=float(attrs.get("lammps_run_time_s", 0.0)),
            steps_run=steps,
            load_steps=mean * sampled if sampled else 0.0,
            steps_loaded=sampled,
            load_max=float(attrs.get("load_average_max", 0.0)),
        )

    @contextmanager
    def chunk(self, steps: int) -> Iterator[None]:
        """Time the LAMMPS call inside as a chunk of ``steps`` steps; sample the load after."""
        tick = time.perf_counter()
        yield
        self.run_time += time.perf_counter() - tick
        self.steps_run += steps
        load = os.getloadavg()[0]
        self.load_steps += load * steps
        self.steps_loaded += steps
        self.load_max = max(self.load_max, load)

    def attrs(self) -> dict:
        """The run file's timing attributes (module docstring)."""
        return {
            "lammps_run_time_s": self.run_time,
            "steps_run": self.steps_run,
            "steps_per_second": self.steps_run / self.run_time if self.run_time > 0 else math.nan,
            "load_average_mean": (
                self.load_steps / self.steps_loaded if self.steps_loaded else math.nan
            ),
            "load_average_max": self.load_max if self.steps_loaded else math.nan,
            "cores": os.cpu_count() or 1,
        }
