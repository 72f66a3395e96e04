"""The MD side of the trade table (:mod:`stickslip.campaigns.md_tradeoff`): its machinery on
the quick study (two grain counts of a shallow layer, one refused time step; seconds), and
its bookkeeping on synthetic answers."""

import math
from dataclasses import asdict

import numpy as np
import pytest

from stickslip.analysis.statistics import convergence
from stickslip.campaigns import md_tradeoff
from stickslip.campaigns.tradeoff import Resolution
from stickslip.core.runformat import read_run
from stickslip.core.tradetable import read_table, write_table

STATISTICS = ("period", "slip_duration", "onset_stress_ratio", "deflection_drop", "v_max")


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return a == b


@pytest.fixture(scope="module")
def quick(tmp_path_factory, lammps):
    """The quick study, run once: (rows, record, runs folder, cache)."""
    base = tmp_path_factory.mktemp("md_tradeoff")
    runs, cache = base / "runs", base / "cache"
    rows, record = md_tradeoff.md_tradeoff(md_tradeoff.QUICK, runs, cache=cache)
    return rows, record, runs, cache


def test_quick_study_refuses_the_large_step_and_costs_grow_with_grains(quick, tmp_path):
    rows, record, runs, cache = quick
    # dt = t_c/10 is refused by the parameter check, with its message, and makes no row
    assert [(e["knob"], e["knob_value"]) for e in record["refused"]] == [("dt_factor", 10.0)]
    refused = record["refused"][0]
    assert "dt_factor = 10.0 is outside the valid range [25, 10000]" in refused["message"]
    assert "a step above t_c/25 is refused" in refused["message_as_dt"]
    assert not [r for r in rows if r["knob"] == "dt_factor" and r["knob_value"] == 10.0]
    assert {r["knob_value"] for r in rows if r["knob"] == "dt_factor"} == {50.0}
    # the cost: each row carries its run's own measured seconds per simulated time unit (wall
    # clock, so never compared between runs here); the work per time unit is deterministic:
    # every step run, and twice the grain-steps at twice the grains, in both scenes
    for entry in record["runs"]:
        run = read_run(entry["file"])
        assert entry["wall_s"] == run.wall_time_s > 0
        assert entry["cost"] == entry["wall_s"] / entry["t_end"]
        assert run.attrs["steps_run"] == run.parameters["n_steps"] > 0
    for scene in ("stick-slip V0=0.1 kappa=10 preload=0.25", "sliding V0=1 kappa=10 preload=0.25"):
        mine = [r for r in rows if r["scene"] == scene and r["knob"] == "grains"]
        assert all(r["cost"] == r["wall_s"] / r["t_span"] > 0 for r in mine)
        work = {}
        for entry in record["runs"]:
            run = read_run(entry["file"])
            if entry["scene"] == scene.split()[0] and run.parameters["dt_factor"] == 50.0:
                work[run.attrs["grains"]] = run.attrs["grains"] * run.attrs["steps_run"]
                work[run.attrs["grains"]] /= run.parameters["t_end"]
        assert work[120] == pytest.approx(2 * work[60], rel=1e-12) and work[60] > 0
    # the grain series is measured against its finest setting, 120 grains
    sliding = {
        r["knob_value"]: r
        for r in rows
        if r["knob"] == "grains" and r["observable"] == "sliding_stress_ratio"
    }
    assert sliding[60.0]["reference"] == sliding[120.0]["value"]
    assert sliding[120.0]["rel_error"] == 0.0
    assert sliding[60.0]["rel_error"] == pytest.approx(
        abs(sliding[60.0]["value"] / sliding[120.0]["value"] - 1.0), rel=1e-12
    )
    assert all(r["sem"] > 0 for r in sliding.values())
    # the depth series keeps the base's length and stacks depth * Lx grains
    depth = {r["knob_value"]: r["settings"] for r in rows if r["knob"] == "depth"}
    assert depth[5.0] == "grains=60 kn=200000 dt_factor=50 seed=1 ke_tol=1e-05 settle_chunk=1 Lx=12"
    assert depth[4.0].startswith("grains=48 ") and depth[4.0].endswith(" Lx=12")
    # one run file per setting and scene (the depth's finest is the base), no checkpoints
    assert len(list(runs.glob("*.h5"))) == 6
    assert not list(runs.glob("*.restart"))
    # rows read back equal rows written
    write_table(rows, tmp_path / "md_tradeoff.csv")
    back = read_table(tmp_path / "md_tradeoff.csv")
    key = lambda r: (r["scene"], r["observable"], r["knob"], r["knob_value"])  # noqa: E731
    assert len(back) == len(rows)
    for written, read in zip(sorted(rows, key=key), sorted(back, key=key), strict=True):
        assert written.keys() == read.keys()
        assert all(_same(written[k], read[k]) for k in written), (written, read)


def test_reuse_reads_the_runs_instead_of_running_them(quick):
    rows, _, runs, cache = quick
    stamps = {p: p.stat().st_mtime_ns for p in runs.glob("*.h5")}
    again, _ = md_tradeoff.md_tradeoff(md_tradeoff.QUICK, runs, cache=cache, reuse=True)
    assert {p: p.stat().st_mtime_ns for p in runs.glob("*.h5")} == stamps
    assert [r["wall_s"] for r in again] == [r["wall_s"] for r in rows]


def _answers(values: dict, sem: float = 0.1) -> dict:
    return {
        key: {"x": {"value": v, "sem": sem, "wall_s": 2.0 * key[1], "t_span": 4.0}}
        for key, v in values.items()
    }


def test_references_are_the_finest_setting_and_the_seed_mean():
    res = [Resolution("md", "kn", kn, {"kn": kn}) for kn in (2e5, 5e4, 1e4)]
    res += [Resolution("md", "seed", s, {"seed": s}) for s in (1.0, 2.0, 3.0)]
    values = {("kn", 2e5): 1.0, ("kn", 5e4): 1.5, ("kn", 1e4): 3.0}
    values |= {("seed", 1.0): 1.0, ("seed", 2.0): 2.0, ("seed", 3.0): 6.0}
    rows = md_tradeoff.series_rows("scene", res, _answers(values))
    error = {(r["knob"], r["knob_value"]): r["rel_error"] for r in rows}
    assert error[("kn", 2e5)] == 0.0 and error[("kn", 1e4)] == pytest.approx(2.0)
    assert error[("seed", 1.0)] == pytest.approx(2.0 / 3.0)  # against the seeds' mean, 3
    assert error[("seed", 3.0)] == pytest.approx(1.0)
    assert {r["sem"] for r in rows} == {0.1}
    assert [r["cost"] for r in rows if r["knob"] == "seed"] == [0.5, 1.0, 1.5]


def test_the_standard_error_of_independent_slips_falls_as_one_over_root_n():
    values = np.random.default_rng(5).normal(10.0, 2.0, 400)
    record = asdict(convergence(values))
    stats = {"convergence": {"statistics": dict.fromkeys(STATISTICS, record)}}
    found = md_tradeoff.convergence_with_slips(stats)["period"]
    assert found["exponent"] == pytest.approx(-0.5, abs=0.05)
    assert found["relative_sem"][-1] == pytest.approx(record["sem"] / record["mean"])
    # (std / (5 % of the mean))^2 = (2/0.5)^2 = 16 slips, within the sample's scatter
    assert found["slips_for_5_percent"] == pytest.approx(16.0, rel=0.2)
    # a mean that drifts over the events: the standard error of the first n grows instead
    trend = asdict(convergence(np.linspace(1.0, 3.0, 50)))
    drifting = {"convergence": {"statistics": dict.fromkeys(STATISTICS, trend)}}
    assert md_tradeoff.convergence_with_slips(drifting)["period"]["exponent"] > 0
