"""Shared test setup: a non-interactive matplotlib backend, a seeded generator, LAMMPS (or a
skip), and the MD tests' small scene: one small packing (120 grains, Lx = 40) per test session,
the command line, and runs stopped by a signal at a known checkpoint (the test hook of
:mod:`stickslip.orchestrate.launch`), so that no test races the clock."""

import math
import os
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest

from stickslip.cli.md import options_for
from stickslip.orchestrate.launch import TEST_SIGNAL_HOOK
from stickslip.orchestrate.parameters import MDParameters

matplotlib.use("Agg")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


REQUIRE_LAMMPS = "STICKSLIP_REQUIRE_LAMMPS"  # set (to 1) by .ci/run: no skip, a failure


@pytest.fixture(scope="session")
def lammps():
    """LAMMPS loaded and its ``lmp`` executable found, or the test skipped with the reason (an
    installation without them); where ``STICKSLIP_REQUIRE_LAMMPS`` is set, as in CI, a
    failure fails the test instead."""
    from stickslip.orchestrate.lammps_loader import LammpsUnavailable, load_lammps
    from stickslip.orchestrate.packing import lmp_executable

    try:
        load_lammps()
        lmp_executable()  # stickslip md prepares its packings with it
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


class StopHook:
    """Runs stopped at a known step through launch's test hook
    (``STICKSLIP_TEST_SIGNAL_AFTER_CHECKPOINT``)."""

    @staticmethod
    def env(k: int, signal_name: str, target: str = "self") -> dict[str, str]:
        """The environment of a ``stickslip md`` process whose rank 0 sends ``signal_name``
        to ``target`` right after its ``k``-th checkpoint's run file is written."""
        return {**os.environ, TEST_SIGNAL_HOOK: f"{k}:{signal_name}:{target}"}

    @staticmethod
    def every(p: MDParameters, restart_every: int) -> int:
        """Steps between checkpoints: ``restart_every`` rounded up to whole contact samples."""
        return p.n_sample * math.ceil(restart_every / p.n_sample)

    @classmethod
    def checkpoint_step(cls, p: MDParameters, restart_every: int, k: int) -> int:
        """Step of a fresh run's ``k``-th checkpoint."""
        return k * cls.every(p, restart_every)

    @classmethod
    def stop_step(cls, p: MDParameters, restart_every: int, k: int) -> int:
        """Step at which a stop signal sent after checkpoint ``k`` ends the run: the next
        chunk (one contact sample later), where its last checkpoint is written."""
        return cls.checkpoint_step(p, restart_every, k) + p.n_sample


@pytest.fixture(scope="session")
def stop_hook() -> type[StopHook]:
    """:class:`StopHook`: the hook's environment and the steps where the run stops."""
    return StopHook
