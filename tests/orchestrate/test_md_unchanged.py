"""The sheared run's results stay what they were: the series and the per-bin rho and v of
fixed small runs against a golden file (``data/md_unchanged.npz``) recorded with the code as it
was before the contact sampling was made cheaper (contacts computed once per sample, the series
read a column per call, atom IDs mapped through a table).

The cases (the small scene, 120 grains, Lx = 40, sliding: V0 = 1, kappa = 500) cover one rank
and two, the default cadence with a last chunk and profile cut short (t_end = 1), and a fine
cadence in finer bins with checkpoints written mid-run (their ``run 0`` perturbs the run).
Granular runs repeat bit for bit in the same process layout with the same LAMMPS build (the
recording checks that each case repeats), and the dynamics is chaotic: a change in the
arithmetic of the run would part the series far beyond round-off within a time unit. So the
series must agree to round-off and rho, v (stored as float32) to float32 round-off; the runs of
this code reproduce the file bit for bit. The packing is checked first: one that differs from
the golden file's (another LAMMPS build) makes the comparison meaningless, and the test is
skipped saying so.

Record the golden file again (only with code whose results are to be the reference) with
``python tests/orchestrate/test_md_unchanged.py --record``.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stickslip.cli.md import options_for
from stickslip.core.runformat import read_run
from stickslip.orchestrate.parameters import MDParameters

GOLDEN = Path(__file__).parent / "data" / "md_unchanged.npz"
SMALL = MDParameters(grains=120, Lx=40.0, ke_tol=1e-5, settle_chunk=1.0)  # conftest's packing
SLIDING = {"V0": 1.0, "kappa": 500.0}
CASES = {
    # name: (parameters, extra stickslip md options)
    "serial": (replace(SMALL, t_end=1.0, **SLIDING), ()),
    "np2": (replace(SMALL, t_end=1.0, **SLIDING), ("--np", "2")),
    "fine_checkpoints": (
        replace(
            SMALL, t_end=0.5, sample_interval=0.02, profile_interval=0.1, bin_width=0.5, **SLIDING
        ),
        ("--restart-every", "1000"),
    ),
}
SERIES = ("t", "x", "V", "sigma", "F", "Delta")
PACKING_SUMMARY = ("ft_sum", "plate_y", "grains_top")


def run_case(name: str, cache: Path, out: Path) -> dict[str, np.ndarray]:
    """Run one case in a process of its own; its series and profiles, by name."""
    p, extra = CASES[name]
    cmd = [sys.executable, "-m", "stickslip.cli", "md", "--quiet", "--cache", str(cache)]
    cmd += [*options_for(p), "--out", str(out), *extra]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    run = read_run(out)
    found = {f"series_{k}": np.asarray(getattr(run.series, k)) for k in SERIES}
    found["series_plate_height"] = np.asarray(run.series.extra["plate_height"])
    for k in ("y", "t", "rho", "v"):
        found[f"profiles_{k}"] = np.asarray(getattr(run.profiles, k))
    return found


def packing_summary(cache: Path) -> np.ndarray:
    """The small packing's summary numbers (the state every case starts from)."""
    from stickslip.orchestrate.packing import find_packing

    packing = find_packing(SMALL, cache)
    return np.array([packing.summary[k] for k in PACKING_SUMMARY], dtype=float)


@pytest.fixture(scope="module")
def golden(small_cache):
    with np.load(GOLDEN) as data:
        stored = dict(data)
    if not np.array_equal(stored["packing_summary"], packing_summary(small_cache)):
        pytest.skip(
            "the small packing differs from the one the golden file was recorded with "
            "(another LAMMPS build?): the results cannot be compared bit for bit"
        )
    return stored


@pytest.mark.usefixtures("lammps")
@pytest.mark.parametrize("name", list(CASES))
def test_series_and_profiles_are_those_recorded(name, golden, small_cache, tmp_path):
    found = run_case(name, small_cache, tmp_path / "run.h5")
    for key, value in found.items():
        want = golden[f"{name}/{key}"]
        assert value.shape == want.shape, key
        if key.startswith("series_") or key in ("profiles_y", "profiles_t"):
            np.testing.assert_allclose(value, want, rtol=1e-12, atol=1e-12, err_msg=key)
        else:  # float32, NaN in bins without contacts or grains
            scale = np.nanmax(np.abs(want))
            np.testing.assert_allclose(value, want, rtol=2e-6, atol=2e-7 * scale, err_msg=key)


def record(cache: Path, work: Path) -> None:
    """Run every case twice (they must agree bit for bit) and write the golden file."""
    from stickslip.orchestrate.packing import ensure_packing

    ensure_packing(SMALL, cache)
    stored = {"packing_summary": packing_summary(cache)}
    for name in CASES:
        first = run_case(name, cache, work / f"{name}-1.h5")
        again = run_case(name, cache, work / f"{name}-2.h5")
        for key, value in first.items():
            if not np.array_equal(value, again[key], equal_nan=True):
                raise SystemExit(f"{name}: {key} differs between two runs; nothing recorded")
            stored[f"{name}/{key}"] = value
    GOLDEN.parent.mkdir(exist_ok=True)
    np.savez_compressed(GOLDEN, **stored)
    print(f"wrote {GOLDEN} ({', '.join(CASES)})")


if __name__ == "__main__":
    import tempfile

    if sys.argv[1:] != ["--record"]:
        raise SystemExit(f"usage: python {sys.argv[0]} --record")
    with tempfile.TemporaryDirectory(prefix="md-unchanged-") as tmp:
        record(Path(tmp) / "md-packings", Path(tmp))
