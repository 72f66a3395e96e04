"""``stickslip md`` refuses bad input before anything starts: one line per problem, naming
the parameter, its value and the valid range; no packing, no LAMMPS, no file."""

import math

import pytest

from stickslip.cli import main
from stickslip.core.runformat import Run, Series, write_run
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.parameters import (
    DT_LIMIT_FACTOR,
    MIN_LAYER_DEPTH,
    SETTLED_FRACTION,
    MDParameters,
    collision_time,
)


@pytest.fixture
def nothing_may_start(monkeypatch):
    """Make preparing a packing or starting LAMMPS fail the test."""

    def forbidden(*_args, **_kwargs):
        raise AssertionError("work started despite bad input")

    monkeypatch.setattr("orchestrate.packing.ensure_packing", forbidden)
    monkeypatch.setattr("orchestrate.packing.find_packing", forbidden)
    monkeypatch.setattr("orchestrate.lammps_loader.load_lammps", forbidden)
    monkeypatch.setattr("orchestrate.engine.Engine.__init__", forbidden)


def refused(capsys, argv: list[str]) -> list[str]:
    """Run ``stickslip md ARGV``; it must exit with status 2. Its error lines."""
    capsys.readouterr()
    assert main(["md", *argv]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert all(ln.startswith("stickslip md: error: ") for ln in lines)
    return [ln.removeprefix("stickslip md: error: ") for ln in lines]


def test_every_problem_is_named_once_and_nothing_starts(nothing_may_start, capsys, tmp_path):
    cache, out, log = tmp_path / "cache", tmp_path / "run.h5", tmp_path / "log.lammps"
    argv = ["--grains", "50", "--Lx", "40", "--dt", "1e-3", "--t-end", "2e6", "--V0", "-1"]
    argv += ["--restart-every", "0", "--np", "0"]
    lines = refused(capsys, [*argv, "--cache", str(cache), "--out", str(out), "--log", str(log)])
    expected = ["np = 0 ", "restart_every = 0 ", "grains = 50 ", "dt = 0.001 ", "t_end = 2000000"]
    expected.append("V0 = -1")
    assert len(lines) == len(expected)
    for start in expected:
        (line,) = [ln for ln in lines if ln.startswith(start)]
        assert "valid range" in line
    assert not cache.exists() and not out.exists() and not log.exists()


def test_dt_above_the_measured_energy_bound_is_refused(nothing_may_start, capsys, tmp_path):
    t_c = MDParameters().collision_time
    (line,) = refused(capsys, ["--dt", repr(1.05 * t_c / 25), "--out", str(tmp_path / "r.h5")])
    assert f"valid range (0, {t_c / DT_LIMIT_FACTOR:.4g}]" in line and "energy bound" in line
    (line,) = refused(capsys, ["--dt-factor", "20", "--out", str(tmp_path / "r.h5")])
    assert line.startswith("dt_factor = 20.0 is outside the valid range [25, 10000]")


def test_too_few_grains_for_the_box_are_refused_with_the_fewest_that_fit():
    """A layer thinner than MIN_LAYER_DEPTH under the plate (estimated at the settled area
    fraction) would let the plate touch the bottom row."""
    with pytest.raises(ParameterError) as err:
        MDParameters(grains=50, Lx=40.0)
    (line,) = err.value.problems
    fewest = int(line.split("valid range [")[1].split(",")[0])
    grain_area = math.pi / 4 * (1 + 0.2**2 / 3)  # mean of d^2 over d uniform in [0.8, 1.2]
    assert fewest == math.ceil(MIN_LAYER_DEPTH * 40.0 * SETTLED_FRACTION / grain_area)
    assert MDParameters(grains=fewest, Lx=40.0).layer_depth_estimate >= MIN_LAYER_DEPTH
    with pytest.raises(ParameterError, match=f"grains = {fewest - 1} make a layer"):
        MDParameters(grains=fewest - 1, Lx=40.0)


def test_the_settled_area_fraction_matches_a_prepared_packing(small, small_cache):
    """The estimate behind the grains check, against the small packing's measured layer."""
    from stickslip.orchestrate.packing import find_packing

    measured = find_packing(small, small_cache).layer_depth
    assert small.layer_depth_estimate == pytest.approx(measured, rel=0.1)


def test_a_stiff_spring_on_a_light_plate_is_refused():
    """The plate's period on its spring, 2 pi sqrt(m/kappa), needs 2 x 25 steps, like a
    collision's 25 per half period."""
    p = MDParameters(m=0.1)
    kappa_max = p.m * (2 * math.pi / (2 * DT_LIMIT_FACTOR * p.time_step)) ** 2
    assert MDParameters(m=0.1, kappa=0.99 * kappa_max).kappa < kappa_max
    with pytest.raises(ParameterError) as err:
        MDParameters(m=0.1, kappa=1.01 * kappa_max)
    (line,) = err.value.problems
    assert line.startswith("kappa = ") and f"valid range (0, {kappa_max:.4g}]" in line


def test_a_plate_lighter_than_the_grains_sets_the_collision_time():
    """Its disks (mass M/n_wall) against the lightest grains make the fastest contact."""
    p = MDParameters(m=0.05)
    grain, disk = p.d_lo**2, p.M / p.n_wall
    assert p.m_eff_min == pytest.approx(grain * disk / (grain + disk))
    assert p.collision_time == collision_time(p.kn, p.gamma_n, p.m_eff_min)
    assert p.collision_time < MDParameters().collision_time
    assert MDParameters(m=20.0).m_eff_min == pytest.approx(0.32)


def test_run_file_names_and_modes_are_checked(nothing_may_start, capsys, tmp_path):
    (line,) = refused(capsys, ["--out", str(tmp_path / "a b.h5")])
    assert "whitespace" in line and line.startswith("out = ")
    (line,) = refused(capsys, ["--out", str(tmp_path)])
    assert "is a folder" in line
    (line,) = refused(capsys, [])
    assert line.startswith("out is missing")
    (line,) = refused(capsys, ["--resume", "a.h5", "--from-state", "b.h5"])
    assert line.startswith("from_state = 'b.h5' with resume = 'a.h5'")
    (line,) = refused(capsys, ["--resume", "a.h5", "--out", "b.h5"])
    assert line.startswith("out = 'b.h5' with resume = 'a.h5'")


def test_resume_needs_an_md_run_file_with_a_checkpoint(nothing_may_start, capsys, tmp_path):
    missing = tmp_path / "none.h5"
    (line,) = refused(capsys, ["--resume", str(missing)])
    assert line.startswith(f"resume = '{missing}'") and "no such file" in line
    bare = tmp_path / "bare.h5"
    series = Series(*([[0.0, 1.0]] * 6))
    write_run(bare, Run(model="md", parameters={"dt": 0.1}, series=series, complete=False))
    (line,) = refused(capsys, ["--resume", str(bare)])
    assert "records no restart file" in line
    (line,) = refused(capsys, ["--from-state", str(bare), "--out", str(tmp_path / "new.h5")])
    assert line.startswith(f"from_state = '{bare}'") and "records no restart file" in line
