"""MD answers to a tolerance and MD ensembles, on a tiny layer (120 grains, Lx = 40): the
seeds run side by side, their slips pooled, the run stops when the standard error meets
the tolerance, and an answer asked again reuses its runs."""

import json

import pytest

from stickslip.analysis import load_run
from stickslip.campaigns import scenes
from stickslip.cli import main

TINY = {"grains": 120, "Lx": 40.0, "ke_tol": 1e-5, "settle_chunk": 1.0, "preload": 0.25}
SCENE = """question = "onset_stress_ratio"
tolerance = 0.2
model = "md"
[parameters]
V0 = 0.1
kappa = 10.0
[run]
t_end = 20.0
[md]
grains = 120
Lx = 40.0
ke_tol = 1e-5
settle_chunk = 1.0
preload = 0.25
V_tr = 0.05
"""

pytestmark = pytest.mark.usefixtures("lammps")


def test_an_md_question_stops_when_its_error_meets_the_tolerance(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    (tmp_path / "tiny.toml").write_text(SCENE)
    folder = tmp_path / "answer"
    args = ["scene", str(tmp_path / "tiny.toml"), "--out", str(folder), "--json"]
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["model"] == "md" and report["met"] and report["seeds"] == [1, 2]
    assert report["error"] <= 0.2 * abs(report["answer"])
    assert report["n_events"] >= 10 and sum(report["events_per_seed"]) == report["n_events"]
    assert 0.1 < report["answer"] < 0.4  # |sigma|/m at onset of this layer
    assert 0.5 < report["coverage"]["within_2_sem"] <= 1.0
    # the knobs come from the MD trade table, the grains from the scene
    assert report["grains"] == 120 and "dt_factor" in report["why"]
    segments = sorted(folder.glob("seed*/segment*.h5"))
    assert len(segments) == 2 * report["rounds"]
    for later in [s for s in segments if not s.name.endswith("000.h5")]:
        assert load_run(later).attrs["from_state"]  # each segment continues the one before
    stamps = {s: s.stat().st_mtime_ns for s in segments}
    assert main(args) == 0  # asked again: the same answer from the same runs
    again = json.loads(capsys.readouterr().out)
    assert again["answer"] == report["answer"] and again["rounds"] == report["rounds"]
    assert {s: s.stat().st_mtime_ns for s in segments} == stamps


def test_md_seeds_run_side_by_side_and_pool_their_slips(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    options = [f"--{k.replace('_', '-')}={v}" for k, v in TINY.items()]
    args = ["md", "--seeds", "2", *options, "--V0", "0.1", "--kappa", "10", "--V-tr", "0.05"]
    args += ["--t-end", "20", "--quiet", "--out", str(tmp_path / "ensemble")]
    assert main(args) == 0
    record = json.loads((tmp_path / "ensemble" / "statistics.json").read_text())
    onset = record["statistics"]["onset_stress_ratio"]
    assert record["seeds"] == [1, 2] and len(onset["n_per_run"]) == 2
    assert sum(onset["n_per_run"]) == onset["n"] > 0
    runs = [load_run(tmp_path / "ensemble" / f"seed{s}" / "segment000.h5") for s in (1, 2)]
    assert [r.parameters["seed"] for r in runs] == [1, 2]
    assert runs[0].series.sigma[-1] != runs[1].series.sigma[-1]  # two packings, two histories
    capsys.readouterr()
    other = [a if a != "20" else "25" for a in args]
    assert main(other) == 2  # the folder holds an ensemble of other settings
    assert "holds an ensemble of other settings" in capsys.readouterr().err


def test_md_knobs_are_the_cheapest_the_equivalence_rule_admits_at_the_scenes_tolerance():
    scene = scenes.Scene(question="period", tolerance=0.1, model="md")
    choice = scenes.choose(scene, [])
    assert choice.model == "md" and set(choice.settings) >= {"dt_factor", "kn"}
    assert "within +-0.1" in choice.reason
