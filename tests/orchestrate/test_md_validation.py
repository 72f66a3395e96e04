"""``stickslip md`` refuses bad input before anything starts: one line per problem, naming
the parameter, its value and the valid range; no packing, no LAMMPS, no file.

Nothing here needs LAMMPS: every test runs with it hidden (``import lammps`` fails, loading
it raises LammpsUnavailable), and the refusals also with the preparation and LAMMPS made to
fail the test if they start.
"""

import math
import sys

import pytest

from stickslip.cli import main
from stickslip.core.runformat import Run, Series, write_run
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.launch import TEST_SIGNAL_HOOK
from stickslip.orchestrate.parameters import (
    DT_LIMIT_FACTOR,
    MAX_OVERLAP,
    MIN_LAYER_DEPTH,
    SETTLED_FRACTION,
    MDParameters,
    collision_time,
)


@pytest.fixture(autouse=True)
def no_lammps(monkeypatch):
    """LAMMPS hidden, as on a machine without it: ``import lammps`` raises ImportError and
    loading it (also where a test before loaded it) raises LammpsUnavailable."""
    from stickslip.orchestrate.lammps_loader import LammpsUnavailable

    def unavailable():
        raise LammpsUnavailable("hidden by the test")

    monkeypatch.setitem(sys.modules, "lammps", None)
    for module in ("lammps_loader", "packing", "engine"):
        monkeypatch.setattr(f"stickslip.orchestrate.{module}.load_lammps", unavailable)


@pytest.fixture
def nothing_may_start(monkeypatch):
    """Make preparing a packing or starting LAMMPS fail the test."""

    def forbidden(*_args, **_kwargs):
        raise AssertionError("work started despite bad input")

    monkeypatch.setattr("stickslip.orchestrate.packing.ensure_packing", forbidden)
    monkeypatch.setattr("stickslip.orchestrate.packing.find_packing", forbidden)
    monkeypatch.setattr("stickslip.orchestrate.lammps_loader.load_lammps", forbidden)
    monkeypatch.setattr("stickslip.orchestrate.engine.Engine.__init__", forbidden)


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


def test_a_malformed_test_signal_hook_is_refused_before_work(
    nothing_may_start, capsys, tmp_path, monkeypatch
):
    """launch's test hook (STICKSLIP_TEST_SIGNAL_AFTER_CHECKPOINT=K:SIGNAL[:TARGET]) says
    what it accepts instead of stopping no run."""
    for value in ("0:SIGTERM", "1:SIGHUP", "1:SIGTERM:mpirun", "one:SIGINT", "1"):
        monkeypatch.setenv(TEST_SIGNAL_HOOK, value)
        (line,) = refused(capsys, ["--out", str(tmp_path / "r.h5")])
        assert line.startswith(f"{TEST_SIGNAL_HOOK} = {value!r}; valid: K:SIGNAL[:TARGET]")
    assert not (tmp_path / "r.h5").exists()


def test_layers_that_cannot_settle_are_refused_with_the_bound():
    """The preparation's measured failures (orchestrate/parameters.py): a plate over 400,
    contacts too soft for the load, a plate slower to settle than the checks allow, and a
    layer with neither damping nor friction. Each line names the parameter and its bound,
    and the bound itself is accepted."""
    with pytest.raises(ParameterError) as err:
        MDParameters(m=401.0)
    assert err.value.problems == ["m = 401.0 is outside the valid range (0, 400]"]
    # the bottom row's overlap (m + W)/kn, W the grains' weight per length
    p = MDParameters(grains=120, Lx=40.0)
    load = 20.0 + 120 * (1 + 0.2**2 / 3) / 40.0
    assert p.layer_weight == pytest.approx(load - 20.0)
    kn_min = load / (MAX_OVERLAP * 0.8)
    with pytest.raises(ParameterError) as err:
        MDParameters(grains=120, Lx=40.0, kn=0.99 * kn_min)
    (line,) = err.value.problems
    assert line.startswith(f"kn = {0.99 * kn_min!r} under the plate and the layer")
    assert f"valid range [{kn_min:.4g}, 1e9]" in line
    assert MDParameters(grains=120, Lx=40.0, kn=kn_min * (1 + 1e-12)).kn > kn_min
    # the plate's settling time against settle_chunk x settle_chunks
    slow = MDParameters(m=200.0, kn=2e4, settle_chunks=1000)
    assert slow.plate_settling_time == pytest.approx(20.0 + 250.0)
    with pytest.raises(ParameterError) as err:
        MDParameters(m=200.0, kn=2e4, settle_chunk=1.0)
    (line,) = err.value.problems
    m_max = 200.0 * (80.0 / 250.0) ** (1 / 0.8)
    assert line.startswith("m = 200.0 with kn = 20000: the plate takes about 270 time units")
    assert f"beyond settle_chunk x settle_chunks = 100; valid range (0, {m_max:.4g}]" in line
    assert MDParameters(m=0.999 * m_max, kn=2e4, settle_chunk=1.0).plate_settling_time < 100
    # frictionless layers settled up to 5.2 times slower: the estimate is taken 6 times
    frictionless = MDParameters(mu=0.0, settle_chunks=1000)
    assert frictionless.plate_settling_time == pytest.approx(6 * MDParameters().plate_settling_time)
    with pytest.raises(ParameterError, match="m = 20.0 with kn = 200000 and mu = 0.0: the plate"):
        MDParameters(mu=0.0)
    with pytest.raises(ParameterError, match="gamma_n = 0.0 with mu = 0.0: neither damping"):
        MDParameters(gamma_n=0.0, mu=0.0)
    assert MDParameters(gamma_n=0.0, mu=0.5).gamma_n == 0.0
    # a friction coefficient so small that the tangential history is round-off
    with pytest.raises(ParameterError) as err:
        MDParameters(mu=1e-20)
    assert err.value.problems[0].endswith("valid range: 0 or [1e-12, 10]")
    assert MDParameters(mu=1e-12, settle_chunks=1000).mu == 1e-12


def test_subnormal_numbers_which_lammps_cannot_read_are_refused(nothing_may_start, capsys):
    """LAMMPS reads deck numbers with std::stod, which throws on subnormal doubles: the
    process aborted without a message at V0 = 2.2e-311 (test_md_extremes found it). Any
    parameter, or number derived from them for the decks, is refused instead."""
    (line,) = refused(capsys, ["--V0", "2.225073858507e-311", "--out", "r.h5"])
    assert line.startswith("V0 = 2.225073858507e-311 is a subnormal number")
    assert f"valid range: 0 or a magnitude of at least {sys.float_info.min!r}" in line
    with pytest.raises(ParameterError) as err:  # Delta0 = preload m/kappa
        MDParameters(preload=1e-300, m=1e-3, kappa=4e5, Lx=10.0, grains=30)
    (line,) = err.value.problems
    assert line.startswith("Delta0 = 2.5e-309 (derived from the parameters) is a subnormal")
    assert MDParameters(V0=sys.float_info.min).V0 > 0
