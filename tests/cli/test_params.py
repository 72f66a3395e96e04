"""``--params FILE``: a calibration file's constants replace the paper's in continuum, sweep
and scene, and options given explicitly still win."""

import json

from stickslip.analysis import load_run
from stickslip.cli import main
from stickslip.core.calibration_file import CalibratedConstant, write_calibration
from stickslip.core.sweeptable import read_table


def _calibration(path):
    constants = [
        CalibratedConstant("mu_f", 9.0, 0.3, "constitutive_law", 1.1, 0.02, ("a.h5",), ""),
        CalibratedConstant("eps", 0.05, 0.002, "relaxation", 0.9, 0.01, ("b.h5",), ""),
    ]
    return write_calibration(path, constants)


def test_a_calibration_file_sets_the_constants_of_every_model_command(tmp_path, capsys):
    cal = _calibration(tmp_path / "calibration.toml")
    out = tmp_path / "run.h5"
    args = ["continuum", "--model", "reduced", "--t-end", "20", "--quiet"]
    assert main([*args, "--params", str(cal), "--out", str(out)]) == 0
    p = load_run(out).parameters
    assert p["mu_f"] == 9.0 and p["eps"] == 0.05 and p["A"] == 25.0  # the rest: the paper's
    assert main([*args, "--params", str(cal), "--mu-f", "11", "--out", str(out)]) == 0
    assert load_run(out).parameters["mu_f"] == 11.0  # an option given wins

    sweep = ["sweep", "--model", "reduced", "--V0", "0.05:0.1:2", "--direction", "up"]
    sweep += ["--t-point", "20", "--jobs", "1", "--quiet", "--params", str(cal)]
    assert main([*sweep, "--out", str(tmp_path / "sweep")]) == 0
    row = read_table(tmp_path / "sweep" / "sweep.csv")[0]
    point = load_run(tmp_path / "sweep" / "points" / f"{row['key']}.h5")
    assert point.parameters["mu_f"] == 9.0

    capsys.readouterr()
    assert main(["scene", "onset_loose", "--params", str(cal), "--json"]) == 0
    answered = json.loads(capsys.readouterr().out)
    assert main(["scene", "onset_loose", "--json"]) == 0
    paper = json.loads(capsys.readouterr().out)
    assert answered["model"] == paper["model"] == "reduced"
    assert answered["answer"] != paper["answer"]  # the calibrated eps moves the onset


def test_a_bad_calibration_file_is_refused_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("not = [toml")
    out = tmp_path / "run.h5"
    assert main(["continuum", "--params", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.toml" in err[0]
    assert not out.exists()
