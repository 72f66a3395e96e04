"""Shared test setup: a non-interactive matplotlib backend and a seeded generator."""

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
