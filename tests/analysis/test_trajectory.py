"""MD trajectories read with MDAnalysis: a synthetic dump with known grains (exact phi, v and
plate height), and a small MD run whose trajectory must agree with its own run file."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import quad

from stickslip.analysis.trajectory import (
    area_fraction,
    disk_area_below,
    layer_profiles,
    open_trajectory,
    run_layer_profiles,
)
from stickslip.cli import main
from stickslip.core.grains import DepthBins
from stickslip.core.runformat import read_run
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.parameters import GRAIN_DISC_DENSITY

LX = 10.0
PLATE_Y = 11.0  # plate disks of radius 1: the plate's bottom surface at y = 10
# (id, type, radius, depth below the plate's bottom, vx): grains at known depths, written out
# of id order with different radii, so that a radius read against the wrong atom shows
GRAINS = [
    (7, 1, 0.4, -0.5, 0.3),  # inside bin 0 = [-1, 0]
    (3, 1, 0.5, -2.0, 0.2),  # centred on the edge of bins 1 and 2: half in each
    (9, 1, 0.3, -3.2, 0.1),  # a cap of height 0.1 above -3 in bin 2, the rest in bin 3
    (5, 1, 0.45, -4.3, 0.05),  # partly below the last bin, -4: that part is left out
]


def _strip_area(r, centre, lo, hi):
    """Area of a disk between two heights, by quadrature of its chord length."""
    lo, hi = max(lo, centre - r), min(hi, centre + r)
    if hi <= lo:
        return 0.0
    return quad(lambda s: 2.0 * math.sqrt(max(r * r - (s - centre) ** 2, 0.0)), lo, hi)[0]


def write_dump(path, frames, plate_vx=0.5):
    """LAMMPS ``dump custom`` text: plate disks (type 3), a bottom row (2), a driver (4),
    and GRAINS, for each (step, plate lift) in ``frames``."""
    lines = []
    for step, lift in frames:
        atoms = [(100 + i, 3, 1.0, 2.0 * i + 1.0, PLATE_Y + lift, plate_vx) for i in range(5)]
        atoms += [(200 + i, 2, 1.0, 2.0 * i + 1.0, 1.0, 0.0) for i in range(5)]
        atoms += [(300, 4, 0.5, 5.0, 30.0, 0.01)]
        atoms += [(i, t, r, 5.0, PLATE_Y - 1.0 + lift + d, vx) for i, t, r, d, vx in GRAINS]
        lines += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", str(len(atoms))]
        lines += ["ITEM: BOX BOUNDS pp fm pp", f"0 {LX}", "0 40", "-0.5 0.5"]
        lines.append("ITEM: ATOMS id type mass radius x y z vx vy vz")
        for i, t, r, x, y, vx in atoms[::-1]:
            lines.append(f"{i} {t} {math.pi * r * r:.10g} {r} {x} {y} 0 {vx} 0.001 0")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_disk_area_below_a_line_matches_quadrature(rng):
    r, centre = rng.uniform(0.3, 1.2, 50), rng.uniform(-1.0, 1.0, 50)
    height = rng.uniform(-2.0, 2.0, 50)
    expected = [_strip_area(a, c, -10.0, h) for a, c, h in zip(r, centre, height, strict=True)]
    np.testing.assert_allclose(disk_area_below(height, centre, r), expected, rtol=1e-7, atol=1e-10)
    assert disk_area_below(5.0, 0.0, 0.5) == pytest.approx(math.pi / 4)
    assert disk_area_below(-5.0, 0.0, 0.5) == 0.0


def test_synthetic_dump_gives_the_exact_phi_v_and_plate_height(tmp_path):
    path = write_dump(tmp_path / "known.lammpsdump", [(0, 0.0), (2000, 0.05)])
    universe = open_trajectory(path, time_step=5e-4)
    bins = DepthBins(1.0, 4)
    prof = layer_profiles(universe, bins)
    np.testing.assert_allclose(prof.t, [0.0, 1.0])
    np.testing.assert_allclose(prof.plate_height, [PLATE_Y, PLATE_Y + 0.05], atol=1e-6)
    np.testing.assert_allclose(prof.dilation, [0.0, 0.05], atol=1e-6)
    np.testing.assert_allclose(prof.plate_velocity, [0.5, 0.5], rtol=1e-6)
    # phi: each grain's area split between the bins exactly (quadrature, independently)
    expected = [
        sum(_strip_area(r, d, -(k + 1.0), -float(k)) for _, _, r, d, _ in GRAINS) / LX
        for k in range(4)
    ]
    np.testing.assert_allclose(prof.phi, [expected, expected], rtol=1e-5)
    assert expected[0] == pytest.approx(math.pi * 0.16 / LX)
    assert expected[1] == pytest.approx(0.5 * math.pi * 0.25 / LX)
    # v: grain centres by bin (0: 0.3; 1: none; 2: the grain on the edge; 3: two grains, one
    # deeper than the last bin), over the plate velocity 0.5
    np.testing.assert_allclose(prof.v[0], [0.3, np.nan, 0.2, 0.075], rtol=1e-6)
    np.testing.assert_allclose(prof.v_normalised[1], [0.6, np.nan, 0.4, 0.15], rtol=1e-6)
    np.testing.assert_allclose(prof.mean_v_normalised, [0.6, np.nan, 0.4, 0.15], rtol=1e-6)


def test_area_fraction_conserves_the_area_of_disks_inside_the_bins(rng):
    r = rng.uniform(0.4, 0.6, 200)
    depth = rng.uniform(-9.4, -0.6, 200)
    phi = area_fraction(depth, r, DepthBins(0.7, 14), length=30.0)
    assert np.sum(phi) * 30.0 * 0.7 == pytest.approx(np.pi * np.sum(r**2), rel=1e-12)


def test_a_missing_or_foreign_file_is_refused_by_name(tmp_path):
    with pytest.raises(ParameterError, match="no such file"):
        open_trajectory(tmp_path / "none.lammpsdump", 1e-4)
    bad = tmp_path / "bad.lammpsdump"
    bad.write_text("not a dump\n")
    with pytest.raises(ParameterError, match="trajectory = .*bad.lammpsdump"):
        open_trajectory(bad, 1e-4)
    with pytest.raises(ParameterError, match="time_step"):
        open_trajectory(bad, 0.0)


def test_dump_interval_is_validated_before_any_work(tmp_path, capsys):
    assert main(["md", "--dump-interval", "-1", "--out", str(tmp_path / "r.h5")]) == 2
    assert "dump_interval = -1" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_analyze_refuses_a_trajectory_for_a_continuum_run(tmp_path, capsys):
    run = tmp_path / "pde.h5"
    args = ["continuum", "--model", "reduced", "--t-end", "20", "--quiet", "--out", str(run)]
    assert main(args) == 0
    dump = write_dump(tmp_path / "known.lammpsdump", [(0, 0.0)])
    assert main(["analyze", str(run), "--trajectory", str(dump)]) == 2
    assert "records no depth bins of grains" in capsys.readouterr().err
    assert main(["analyze", str(run), "--profiles-out", str(tmp_path / "p.json")]) == 2
    assert "--trajectory" in capsys.readouterr().err


# ---------------------------------------------------------------- a small MD run
# 200 grains, one time unit; the preload makes the plate slip at once; one contact sample per
# stored profile and a frame at every sample
SMALL_RUN = (
    "--grains 200 --Lx 40 --ke-tol 1e-5 --settle-chunk 1.0 --V0 0.05 --preload 0.5 "
    "--t-end 1.0 --seed 3 --profile-interval 0.08 --dump-interval 0.08"
).split()


@pytest.fixture(scope="module")
def md_run(tmp_path_factory, lammps):
    folder = tmp_path_factory.mktemp("md")
    out = folder / "run.h5"
    cmd = [sys.executable, "-m", "stickslip.cli", "md", *SMALL_RUN]
    cmd += ["--cache", str(folder / "cache"), "--out", str(out), "--quiet"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return out


def test_the_trajectory_agrees_with_its_run_file(md_run):
    run = read_run(md_run)
    dump = md_run.with_suffix(".lammpsdump")
    assert dump.is_file() and run.attrs["trajectory"] == dump.name
    assert not [f for f in md_run.parent.iterdir() if f.name.startswith(".")]
    p = run.parameters
    assert p["dump_steps"] == p["n_sample"] and p["samples_per_profile"] == 1
    prof = run_layer_profiles(run, dump)
    # a frame at t = 0 and after every contact sample (the last, shorter chunk has none)
    n_frames = p["n_steps"] // p["n_sample"] + 1
    np.testing.assert_allclose(prof.t, np.arange(n_frames) * p["n_sample"] * p["dt"], rtol=1e-12)
    s = run.series
    at = np.searchsorted(s.t, prof.t - 1e-9)
    assert np.abs(s.t[at] - prof.t).max() < 1e-9
    # MDAnalysis keeps positions and velocities in single precision
    np.testing.assert_allclose(prof.plate_height, s.extra["plate_height"][at], atol=2e-6)
    np.testing.assert_allclose(prof.plate_velocity, s.V[at], atol=1e-6)
    assert s.V[at].max() > 0.1  # the preloaded plate slips: the profiles are not all zero
    # the run's v profile (orchestrate.profiles, one snapshot each) at the same times
    stored = run.profiles
    same = np.flatnonzero(np.abs(stored.t[:, None] - prof.t[None, :]).min(axis=1) < 1e-9)
    assert same.size == n_frames - 1
    frames = [int(np.argmin(np.abs(prof.t - stored.t[i]))) for i in same]
    np.testing.assert_allclose(prof.v[frames], stored.v[same], atol=1e-6)
    # the layer is sheared from above: v_x/V decays with depth, below the plate's velocity
    shape = prof.mean_v_normalised
    assert np.all(np.diff(shape) < 0) and 0 < shape[-1] < shape[0] < 1
    # a random packing of polydisperse disks, away from the walls
    assert np.all((prof.mean_phi[1:-1] > 0.7) & (prof.mean_phi[1:-1] < 0.88))


def test_radii_masses_and_positions_come_through_together(md_run):
    """The radius (an extra column, sorted by id) belongs to the atom whose mass (a topology
    attribute) the deck set from it, m = (4/pi) pi r^2; bins from a wall radius above the
    plate's bottom (grains reach into the dips between its disks) down past the bottom row
    hold all the grains' area."""
    run = read_run(md_run)
    p = run.parameters
    universe = open_trajectory(md_run.with_suffix(".lammpsdump"), p["dt"])
    grains, plate = universe.select_atoms("type 1"), universe.select_atoms("type 3")
    radius = universe.trajectory.ts.data["radius"][grains.ix]
    np.testing.assert_allclose(grains.masses, GRAIN_DISC_DENSITY * np.pi * radius**2, rtol=1e-8)
    assert radius.min() >= p["d_lo"] / 2 and radius.max() <= p["d_hi"] / 2
    top = plate.center_of_mass()[1]  # the plate's centre line, a wall radius above its bottom
    bins = DepthBins(p["bin_width"], len(run.profiles.y) + 4)
    phi = area_fraction(grains.positions[:, 1] - top, radius, bins, p["Lx"])
    assert np.sum(phi) * p["Lx"] * bins.width == pytest.approx(np.pi * np.sum(radius**2))


def test_analyze_prints_and_saves_the_profiles(md_run, tmp_path, capsys):
    dump = md_run.with_suffix(".lammpsdump")
    saved = tmp_path / "profiles.json"
    args = ["analyze", str(md_run), "--trajectory", str(dump), "--profiles-out", str(saved)]
    assert main([*args, "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    record = json.loads(saved.read_text())
    assert stats["trajectory"] == record["summary"]
    assert record["sources"]["trajectory"] == str(dump) and record["git_commit"]
    assert record["units"]["phi"].startswith("1")
    frames = stats["trajectory"]["frames"]
    assert np.shape(record["phi"]) == (frames, len(stats["trajectory"]["y"]))
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "v_x/V" in text and f"{frames} frames" in text
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]


def test_the_deck_dumps_on_the_sampled_steps_only_when_asked():
    from stickslip.orchestrate.decks import render_shear
    from stickslip.orchestrate.parameters import MDParameters

    p = MDParameters(grains=200, Lx=40.0, dump_interval=0.24)  # three samples of 0.08
    deck = render_shear(p, "packing.restart", outputs="files")
    line = next(ln for ln in deck.splitlines() if ln.startswith("dump            trajectory"))
    assert f"custom {3 * p.n_sample} trajectory.lammpsdump id type mass radius" in line
    assert "dump            trajectory" not in render_shear(MDParameters(), "packing.restart")
