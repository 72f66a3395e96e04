"""Shared test setup: a non-interactive matplotlib backend, a seeded generator, LAMMPS (or a
skip), and the MD tests' small scene: one small packing (120 grains, Lx = 40) per test session,
the command line, and a way to wait for a running command's checkpoints."""

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import matplotlib
import numpy as np
import pytest

from stickslip.orchestrate.launch import options_for
from stickslip.orchestrate.parameters import MDParameters

matplotlib.use("Agg")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


REQUIRE_LAMMPS = "STICKSLIP_REQUIRE_LAMMPS"  # set (to 1) by .ci/run: no skip, a failure


@pytest.fixture(scope="session")
def lammps():
    """LAMMPS loaded, or the test skipped with the reason (an installation without it); where
    ``STICKSLIP_REQUIRE_LAMMPS`` is set, as in CI, a failed load fails the test instead."""
    from stickslip.orchestrate.lammps_loader import LammpsUnavailable, load_lammps

    try:
        load_lammps()
    except LammpsUnavailable as err:  # pragma: no cover - depends on the installation
        if os.environ.get(REQUIRE_LAMMPS):
            pytest.fail(f"LAMMPS unavailable with {REQUIRE_LAMMPS} set: {err}")
        pytest.skip(f"LAMMPS unavailable: {err}")


SMALL = MDParameters(grains=120, Lx=40.0, ke_tol=1e-5, settle_chunk=1.0, V0=0.05, t_end=0.3)


@pytest.fixture(scope="session")
def small() -> MDParameters:
    """The small scene's parameters (replace V0, t_end, ... per test)."""
    return SMALL


@pytest.fixture(scope="session")
def small_cache(tmp_path_factory, lammps) -> Path:
    """A packing cache holding the small scene's packing (prepared once per session)."""
    from stickslip.orchestrate.packing import ensure_packing

    cache = tmp_path_factory.getbasetemp() / "md-packings"
    ensure_packing(SMALL, cache)
    return cache


@pytest.fixture(scope="session")
def md_command(small_cache):
    """``md_command(p, *extra)``: the ``stickslip md`` command line for ``p`` (quiet)."""

    def command(p: MDParameters | None, *extra: str) -> list[str]:
        argv = [sys.executable, "-m", "stickslip.cli", "md", "--quiet"]
        argv += ["--cache", str(small_cache)]
        return argv + (options_for(p) if p is not None else []) + list(extra)

    return command


def checkpoint_steps(run_file: Path) -> list[int]:
    """Steps of the restart files beside ``run_file``."""
    pattern = re.compile(re.escape(run_file.name) + r"\.(\d+)\.restart$")
    found = (pattern.match(f.name) for f in run_file.parent.iterdir())
    return sorted(int(m.group(1)) for m in found if m)


@pytest.fixture
def wait_for_checkpoint():
    """``wait_for_checkpoint(proc, run_file, step)``: wait until the running ``proc`` has
    written its run file and a checkpoint at ``step`` or later (fails if it ends first)."""

    def wait(proc: subprocess.Popen, run_file: Path, step: int = 1, timeout: float = 120.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            assert proc.poll() is None, "the run ended before the checkpoint"
            steps = checkpoint_steps(run_file)
            if run_file.exists() and steps and steps[-1] >= step:
                return steps[-1]
            time.sleep(0.01)
        raise AssertionError(f"no checkpoint at step {step} after {timeout} s")

    return wait
