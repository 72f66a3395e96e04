"""Shared test setup: a non-interactive matplotlib backend and a seeded generator."""

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def lammps():
    """LAMMPS loaded, or the test skipped with the reason (an installation without it)."""
    from orchestrate.lammps_loader import LammpsUnavailable, load_lammps

    try:
        load_lammps()
    except LammpsUnavailable as err:  # pragma: no cover - depends on the installation
        pytest.skip(f"LAMMPS unavailable: {err}")
