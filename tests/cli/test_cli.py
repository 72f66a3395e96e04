"""The stickslip command: constants, continuum runs, analysis, and bad input."""

import json
from pathlib import Path

import pytest

from stickslip.analysis.ensemble import join_segments
from stickslip.analysis.slips import slip_statistics
from stickslip.cli import main
from stickslip.core.runformat import read_run


def test_constants_are_computed(capsys):
    assert main(["constants", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert f"{out['C0']:.4g}" == "12.66" and f"{out['C1']:.4g}" == "326.4"
    assert out["delta_stuck_threshold"] == pytest.approx(0.3534, abs=1e-4)
    assert main(["constants", "--json", "--eps", "0.04"]) == 0
    assert json.loads(capsys.readouterr().out)["C1"] == pytest.approx(out["C1"] / 2)


@pytest.mark.parametrize("model", ["pde", "reduced"])
def test_run_then_analyze(tmp_path, capsys, model):
    out = tmp_path / f"{model}.h5"
    args = ["continuum", "--model", model, "--t-end", "400", "--quiet", "--out", str(out)]
    assert main(args) == 0
    assert main(["analyze", str(out), "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["regime"] == "stick-slip" and stats["model"] == model
    for key in (
        "n_slips",
        "period_mean",
        "period_std",
        "slip_duration_mean",
        "onset_stress_ratio_mean",
        "deflection_max_mean",
        "deflection_min_mean",
        "v_max_mean",
        "v_mean",
        "stress_ratio_mean",
    ):
        assert key in stats
    assert main(["analyze", str(out)]) == 0
    assert "onset_stress_ratio_mean" in capsys.readouterr().out


def test_paper_noise_per_step_runs_fixed_steps(tmp_path):
    out = tmp_path / "fixed.h5"
    assert (
        main(
            [
                "continuum",
                "--noise",
                "1e-6",
                "--dt",
                "0.05",
                "--t-end",
                "20",
                "--quiet",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    from stickslip.analysis import load_run

    run = load_run(out)
    assert run.parameters["noise"] == 1e-6 and run.parameters["noise_rate"] == pytest.approx(2e-5)
    assert run.parameters["dt"] == 0.05 and run.attrs["n_steps"] == 400


@pytest.mark.parametrize(
    "args, name",
    [
        (["--m", "-1"], "m"),
        (["--m", "0"], "m"),
        (["--kappa", "0"], "kappa"),
        (["--Ly", "-5"], "Ly"),
        (["--dt", "0"], "dt"),
        (["--dt", "-0.1"], "dt"),
        (["--V0", "-0.01"], "V0"),
        (["--noise=-1e-6"], "noise"),
        (["--noise-rate", "-1"], "noise_rate"),
        (["--model", "lattice"], "model"),
        (["--noise", "1e-6", "--noise-rate", "1e-4"], "noise"),
        (["--dy", "0"], "dy"),
        (["--t-end", "0"], "t_end"),
    ],
)
def test_bad_input_exits_2_naming_the_parameter_and_writes_nothing(tmp_path, capsys, args, name):
    out = tmp_path / "run.h5"
    assert main(["continuum", *args, "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and name in err[0] and ("range" in err[0] or "not" in err[0])
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_analyze_a_missing_file(capsys, tmp_path):
    assert main(["analyze", str(tmp_path / "nope.h5")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_compare_two_models(tmp_path, capsys):
    files = []
    for model in ("reduced", "pde"):
        out = tmp_path / f"{model}.h5"
        assert (
            main(["continuum", "--model", model, "--t-end", "400", "--quiet", "--out", str(out)])
            == 0
        )
        files.append(str(out))
    assert main(["compare", *files, "--json"]) == 0
    rows = {r["statistic"]: r for r in json.loads(capsys.readouterr().out)}
    reduced, pde = rows["onset_stress_ratio_mean"]["values"]
    assert reduced == pytest.approx(0.290, abs=2e-3) and pde == pytest.approx(0.363, abs=2e-3)
    assert rows["onset_stress_ratio_mean"]["relative_difference"][1] > 0.2
    assert main(["compare", *files]) == 0
    assert "| onset_stress_ratio_mean |" in capsys.readouterr().out


DATA = Path(__file__).resolve().parents[2] / "data"
SEGMENTS = DATA / "md_statistics" / "V0.01_kappa10" / "seed1"


@pytest.mark.skipif(not SEGMENTS.is_dir(), reason="the committed MD statistics are not here")
def test_analyze_joins_segments_given_as_files_or_a_folder(capsys):
    """A run continued over segments is analysed as one: its folder, or its files in order,
    give the joined run's slips (more than any one segment holds)."""
    files = sorted(SEGMENTS.glob("segment*.h5"))
    assert main(["analyze", str(SEGMENTS), "--json"]) == 0
    folder = json.loads(capsys.readouterr().out)
    assert main(["analyze", *map(str, files), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_slips"] == folder["n_slips"]
    joined = join_segments([read_run(f) for f in files])
    assert folder["n_slips"] == slip_statistics(joined)["n_slips"]
    assert main(["analyze", str(files[0]), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_slips"] < folder["n_slips"]
    # these runs predate the mobilisation counts: rho exists at the MD's own tolerance only
    assert main(["analyze", str(SEGMENTS), "--sliding-tolerance", "1e-2"]) == 2
    assert "hold rho at 1e-09 only" in capsys.readouterr().err
