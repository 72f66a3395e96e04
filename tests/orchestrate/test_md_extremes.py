"""Property-based search over the MD's validated parameter box, on tiny runs.

The box (:class:`stickslip.orchestrate.parameters.MDParameters`' checks): V0 in [0, 10],
kappa in [1e-3, 1e6] and m in [1e-3, 1e3] (log-uniform; the valid m ends at 400), kn in
[10, 1e9] (log-uniform), mu in [0, 10], polydispersity in [0, 0.5), the time step t_c/50 or
a fraction 0.2 ... 1.05 of its t_c/25 limit, a preload in [0, 1]; tiny runs: 10 to 100
grains under Lx = 10 ... 40, t_end up to 0.5, seeds 1 to 3, ke_tol = 1e-5 (the small scene's),
the default settling checks.

Each draw is either

* refused before anything starts: ``MDParameters`` raises ParameterError, one line per
  problem, and ``stickslip md`` exits with status 2, every line of its error output one of
  those problems ("stickslip md: error: ..."), no packing cache, run file or log made; or
* run by ``stickslip md`` in a process of its own, which exits with 0 (so LAMMPS lost no
  atoms: it stops with "Lost atoms" otherwise), writes a complete run file of every series
  row, with finite series and profiles (NaN only where a bin holds no contact or grain
  centre), and the plate stays above the bottom row with at least half of its prepared
  layer under it all the time (the preparation itself left at least half the layer that the
  grains check estimates).

Each parameter's simplest draw, which the search starts from and shrinks towards, is a
typical value (the small scene's kn, m, kappa and mu = 0.5), so that a failure shrinks to
the parameter that makes it.

A draw whose preparation and run would take more than a budget of atom-steps is shrunk to
it: its layer to the fewest grains the box allows, then to the shortest box, and its run to
a twentieth of a time unit (:func:`shrunk`); only a draw beyond the budget even so (a time
step too small for any preparation: kn above about 1e8, or the lightest plates) is left
out (``assume``), and the default run (``EXAMPLES`` draws and the explicit examples, about
a minute) asserts that LAMMPS ran at least :data:`MIN_RAN` of them, the stiff and the light
corners among them. The slow test searches longer (50 draws, 5 to 10 minutes) with a larger
budget (which reaches kn of about 5e7), and ``STICKSLIP_MD_EXTREMES_EXAMPLES`` and
``STICKSLIP_MD_EXTREMES_BUDGET`` set its number of draws and its budget. The search is
derandomized (the same draws every time) and keeps no database. What it found is kept as
explicit examples (the MD's failures, each now refused by a rule in
``orchestrate/parameters.py`` with its measured reason there; and one run the test's own
check had wrongly failed).
"""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, example, given, settings
from hypothesis import strategies as st

from stickslip.cli.md import MD_OPTIONS, options_for
from stickslip.core.grains import WALL_DIAMETER
from stickslip.core.runformat import read_run
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.parameters import DT_LIMIT_FACTOR, MDParameters

pytestmark = pytest.mark.usefixtures("lammps")  # skipped without LAMMPS, failed in CI

EXAMPLES = 16  # draws of the default run
MIN_RAN = 8
"""Draws (and explicit examples) that LAMMPS must run in the default search."""
SLOW_EXAMPLES = int(os.environ.get("STICKSLIP_MD_EXTREMES_EXAMPLES", "50"))
BUDGET = 1.5e8  # atom-steps of preparation and run per draw, default run (~10 s)
SLOW_BUDGET = float(os.environ.get("STICKSLIP_MD_EXTREMES_BUDGET", "1e9"))  # (~1 min)
FIXED = {"ke_tol": 1e-5}  # the small scene's settling tolerance (preparation in seconds)


def log_uniform(low: float, high: float, centre: float) -> st.SearchStrategy[float]:
    """Log-uniform in [low, high], drawn as an offset of the exponent from ``centre``'s: the
    search's simplest draw (and what it shrinks towards) is ``centre``, a typical value."""
    mid = math.log10(centre)
    offset = st.floats(math.log10(low) - mid, math.log10(high) - mid)
    return offset.map(lambda e: min(max(10.0 ** (mid + e), low), high))


def around(centre: float, low: float, high: float) -> st.SearchStrategy[float]:
    """Uniform in [low, high], drawn as an offset from ``centre`` (the simplest draw)."""
    offset = st.floats(low - centre, high - centre)
    return offset.map(lambda x: min(max(centre + x, low), high))


@st.composite
def boxes(draw) -> dict:
    """One draw of the box; ``dt_fraction`` (None: t_c/50) is dt over its t_c/25 limit. The
    simplest draw is the small scene's plate and contacts on the shallowest layer."""
    Lx = draw(st.floats(10.0, 40.0))
    fewest = math.ceil(2.0 * Lx * 0.8 / (math.pi / 4))  # the grains check's bound, or above
    return {
        "grains": fewest + draw(st.integers(-5, 100 - fewest)),
        "Lx": Lx,
        "polydispersity": draw(st.floats(0.0, 0.499)),
        "kn": draw(log_uniform(10.0, 1e9, 2e5)),
        "mu": draw(st.one_of(around(0.5, 0.0, 10.0), st.just(0.0), st.just(10.0))),
        "m": draw(log_uniform(1e-3, 1e3, 20.0)),
        "kappa": draw(log_uniform(1e-3, 1e6, 2.7)),
        "V0": draw(st.one_of(st.floats(0.0, 10.0), st.just(10.0))),
        "preload": draw(st.floats(0.0, 1.0)),
        "t_end": draw(st.floats(0.01, 0.5)),
        "seed": draw(st.integers(1, 3)),
        "dt_fraction": draw(st.one_of(st.none(), st.floats(0.2, 1.05))),
    }


def fields_of(box: dict) -> dict:
    """The draw's MD parameters; a ``dt_fraction`` gives ``dt`` that fraction of the t_c/25
    limit when the draw without it is valid (else it is left out: the draw is refused)."""
    fields = {k: v for k, v in box.items() if k != "dt_fraction"} | FIXED
    if box["dt_fraction"] is not None:
        try:
            t_c = MDParameters(**fields).collision_time
        except ParameterError:
            return fields
        fields["dt"] = box["dt_fraction"] * t_c / DT_LIMIT_FACTOR
    return fields


def argv_of(fields: dict) -> list[str]:
    """The ``stickslip md`` options that give ``fields``."""
    return [
        x for opt, (a, _, _) in MD_OPTIONS.items() if a in fields for x in (opt, repr(fields[a]))
    ]


def atom_steps(p: MDParameters) -> float:
    """Work of the preparation (pouring, settling: ~30 time units plus the plate's estimated
    settling) and the run, in atom-steps."""
    atoms = p.grains + 2 * p.n_wall + 1
    return atoms * (30.0 + p.plate_settling_time + p.t_end) / p.time_step


def md(argv: list[str]) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "stickslip.cli", "md", "--quiet", *argv]
    return subprocess.run(command, capture_output=True, text=True, timeout=900)


def check_refused(fields: dict, problems: list[str], folder: Path) -> None:
    """One line per problem, the command exits with 2 saying them, nothing made."""
    assert problems and all(line and "\n" not in line for line in problems)
    cache, out, log = folder / "cache", folder / "run.h5", folder / "log.lammps"
    done = md([*argv_of(fields), "--cache", str(cache), "--out", str(out), "--log", str(log)])
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert [ln.removeprefix("stickslip md: error: ") for ln in lines] == problems, lines
    assert not cache.exists() and not out.exists() and not log.exists()


def check_run(p: MDParameters, folder: Path, cache: Path) -> None:
    """The run completes with finite series, no lost atoms, the plate above the layer."""
    out = folder / "run.h5"
    done = md([*options_for(p), "--cache", str(cache), "--out", str(out)])
    assert done.returncode == 0, done.stderr
    assert "Lost atoms" not in done.stderr
    run = read_run(out)
    s = run.series
    assert run.complete and len(s.t) == p.n_steps // p.n_series + 1
    for name in ("t", "x", "V", "sigma", "F", "Delta"):
        assert np.all(np.isfinite(getattr(s, name))), name
    height = s.extra["plate_height"]
    assert np.all(np.isfinite(height))
    # profiles: NaN only marks a bin without contacts (rho) or grain centres (v), as the one
    # at the bottom row can be, or the top one when a light plate fast pulled leaves the
    # layer; no infinities, rho a fraction, grains in the layer's bins at every profile
    rho, v = run.profiles.rho, run.profiles.v
    assert not np.any(np.isinf(rho)) and not np.any(np.isinf(v))
    assert np.all((rho[~np.isnan(rho)] >= 0) & (rho[~np.isnan(rho)] <= 1))
    assert np.all(np.isfinite(v).any(axis=1)) and np.all(np.isfinite(rho).any(axis=1))
    depth = float(run.attrs["layer_depth"])  # plate bottom above the bottom row's top
    assert depth >= 0.5 * p.layer_depth_estimate, (depth, p.layer_depth_estimate)
    above_floor = height - 1.5 * WALL_DIAMETER  # plate centre - its radius - the floor's top
    assert above_floor.min() >= max(0.5 * depth, p.d_lo), (above_floor.min(), depth)


DRAWS = itertools.count()
RAN: list[MDParameters] = []  # what the default search ran


def fewest_grains(Lx: float) -> int:
    """The fewest grains the box draws for a box of length ``Lx`` (the grains check's)."""
    return math.ceil(2.0 * Lx * 0.8 / (math.pi / 4))


def shrunk(p: MDParameters, budget: float) -> MDParameters | None:
    """``p`` within ``budget`` atom-steps (module docstring), or None where even the smallest
    layer and run are beyond it; the physics (contacts, plate, spring, step) is kept."""
    for change in (
        {},
        {"grains": fewest_grains(p.Lx)},
        {"grains": fewest_grains(10.0), "Lx": 10.0},
        {"grains": fewest_grains(10.0), "Lx": 10.0, "t_end": min(p.t_end, 0.05)},
    ):
        try:
            q = replace(p, **change)
        except ParameterError:
            continue
        if atom_steps(q) <= budget:
            return q
    return None


def check_draw(box: dict, budget: float, tmp_root: Path, cache: Path, ran: list) -> None:
    folder = tmp_root / f"draw-{next(DRAWS)}"
    folder.mkdir(parents=True)
    fields = fields_of(box)
    try:
        p = MDParameters(**fields)
    except ParameterError as err:
        event("refused")
        check_refused(fields, err.problems, folder)
        return
    small = shrunk(p, budget)
    assume(small is not None)
    event("ran" if small == p else "ran, shrunk to the budget")
    check_run(small, folder, cache)
    ran.append(small)


# what the search found (each failed after the preparation had started; each now refused
# before it, by the rule in orchestrate/parameters.py named)
FOUND = [
    # a plate of m = 1.25e5 on kn = 2337 pressed grains through the floor, "Lost atoms"
    # (now: m at most 400)
    {"grains": 77, "Lx": 27.74, "polydispersity": 0.499, "kn": 2337.0, "mu": 0.3253,
     "m": 125100.0, "kappa": 0.001455, "V0": 2.009, "preload": 0.0, "t_end": 0.1406,
     "seed": 1, "dt_fraction": None},
    # m = 333 on kn = 316: "Lost atoms" (the overlap rule alone)
    {"grains": 78, "Lx": 38.33, "polydispersity": 0.499, "kn": 316.4, "mu": 0.9554,
     "m": 333.4, "kappa": 1.868, "V0": 5.25, "preload": 1.0, "t_end": 0.1784, "seed": 1,
     "dt_fraction": None},
    # m = 171 on kn = 1421 (overlap ~0.12): "plate not settled after 100 checks"
    {"grains": 95, "Lx": 22.08, "polydispersity": 0.0, "kn": 1421.0, "mu": 0.7323,
     "m": 171.0, "kappa": 2.491e5, "V0": 6.052, "preload": 0.0, "t_end": 0.3914, "seed": 3,
     "dt_fraction": None},
    # m = 639 on kn = 1.9e5 (overlap 0.003): the plate did not settle (m at most 400)
    {"grains": 90, "Lx": 32.77, "polydispersity": 0.499, "kn": 1.897e5, "mu": 0.5816,
     "m": 639.1, "kappa": 2.03e4, "V0": 0.01826, "preload": 0.0, "t_end": 0.07268,
     "seed": 2, "dt_fraction": None},
    # m = 266 on kn = 1.96e4: the plate did not settle (its estimated settling time, 336,
    # beyond the 200 time units of the default checks)
    {"grains": 89, "Lx": 29.35, "polydispersity": 0.4959, "kn": 1.957e4, "mu": 0.9268,
     "m": 266.0, "kappa": 169.6, "V0": 0.00334, "preload": 1.0, "t_end": 0.3885, "seed": 2,
     "dt_fraction": None},
    # a subnormal V0 (2.2e-311): LAMMPS's std::stod threw out_of_range and the process
    # aborted (status -6, no message); now refused, as any subnormal number in a deck
    {"grains": 21, "Lx": 10.0, "polydispersity": 0.0, "kn": 2e5, "mu": 0.0, "m": 20.0,
     "kappa": 2.7, "V0": 2.225073858507e-311, "preload": 0.0, "t_end": 0.5, "seed": 1,
     "dt_fraction": None},
    # frictionless grains in a thin monodisperse layer under the paper's plate: "plate not
    # settled after 100 checks", the grains still sliding (ke 1.2e-5 per grain); now the
    # settling estimate is taken 6 times below mu = 0.001
    {"grains": 41, "Lx": 20.0, "polydispersity": 0.0, "kn": 2e5, "mu": 0.0, "m": 20.0,
     "kappa": 2.7, "V0": 0.0, "preload": 0.0, "t_end": 0.5, "seed": 1, "dt_fraction": None},
    # mu = 5.9e-33: the tangential forces, capped at mu |F_n|, came back from the packing's
    # restart file 24 % off ("LAMMPS did not restore the contact history"); now 0 < mu <
    # 1e-12 is refused
    {"grains": 21, "Lx": 10.0, "polydispersity": 0.0, "kn": 2e5, "mu": 5.928054566615133e-33,
     "m": 20.0, "kappa": 2.7, "V0": 0.0, "preload": 0.0, "t_end": 0.5, "seed": 1,
     "dt_fraction": None},
    # (measured beside the search) m = 800, kn = 2e5, mu = 5: not settled in 400 time units
    {"grains": 60, "Lx": 20.0, "polydispersity": 0.2, "kn": 2e5, "mu": 5.0, "m": 800.0,
     "kappa": 2.7, "V0": 0.01, "preload": 0.0, "t_end": 0.1, "seed": 1, "dt_fraction": None},
]  # fmt: skip
# corners that run: the fastest pull on a stiff spring, preloaded to the plate's weight, on
# soft contacts at the largest friction and the largest step; and a deep frictionless
# monodisperse layer under a light plate on a spring of almost nothing
CORNERS = [
    {"grains": 60, "Lx": 20.0, "polydispersity": 0.2, "kn": 5e3, "mu": 10.0, "m": 20.0,
     "kappa": 1e4, "V0": 10.0, "preload": 1.0, "t_end": 0.5, "seed": 1, "dt_fraction": 1.0},
    # (found by the slow search: the light plate pulled at V0 = 10 with mu = 10 leaves the
    # layer, so the top bin of a profile held no contact; a check of the test, not the MD)
    {"grains": 21, "Lx": 10.0, "polydispersity": 0.0, "kn": 1000.0, "mu": 10.0, "m": 1.0,
     "kappa": 100.0, "V0": 10.0, "preload": 0.0, "t_end": 0.5, "seed": 1, "dt_fraction": None},
    {"grains": 100, "Lx": 10.0, "polydispersity": 0.0, "kn": 2e4, "mu": 0.0, "m": 1.0,
     "kappa": 1e-3, "V0": 10.0, "preload": 0.0, "t_end": 0.5, "seed": 2, "dt_fraction": None},
    # the stiff corner within the budget: kn = 2e7, a hundred times the default, at the
    # largest step, a deep layer shrunk to the budget
    {"grains": 90, "Lx": 20.0, "polydispersity": 0.2, "kn": 2e7, "mu": 0.5, "m": 20.0,
     "kappa": 2.7, "V0": 0.1, "preload": 0.5, "t_end": 0.3, "seed": 1, "dt_fraction": 1.0},
    # the light corner: a plate of m = 0.006 (its disks lighter than a grain set the step)
    {"grains": 42, "Lx": 20.0, "polydispersity": 0.2, "kn": 2e5, "mu": 0.5, "m": 0.006,
     "kappa": 2.7, "V0": 1.0, "preload": 0.0, "t_end": 0.2, "seed": 1, "dt_fraction": None},
]  # fmt: skip
STIFF, LIGHT = CORNERS[-2:]


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> tuple[Path, Path]:
    """(folder for the draws' files, packing cache shared by the draws)."""
    base = tmp_path_factory.mktemp("md_extremes")
    return base / "draws", base / "cache"


def _with_examples(test):
    for box in FOUND + CORNERS:
        test = example(box=box)(test)
    return test


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@_with_examples
@given(box=boxes())
def test_md_over_the_parameter_box(box, root):
    draws, cache = root
    check_draw(box, BUDGET, draws, cache, RAN)


def test_the_search_ran_lammps_on_enough_draws_and_both_corners():
    """After the search above: LAMMPS ran at least MIN_RAN draws, the stiff and the light
    corners among them (the explicit examples come first, so they count even when the
    search above is run alone with -k)."""
    assert len(RAN) >= MIN_RAN, f"LAMMPS ran {len(RAN)} draws"
    kn = [p.kn for p in RAN]
    assert STIFF["kn"] in kn and LIGHT["m"] in [p.m for p in RAN]


@pytest.mark.slow
@settings(
    max_examples=SLOW_EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(box=boxes())
def test_md_over_the_parameter_box_longer(box, root):
    draws, cache = root
    check_draw(box, SLOW_BUDGET, draws, cache, [])
