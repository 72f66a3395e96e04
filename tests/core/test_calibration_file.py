"""The calibration file: written as TOML that tomllib reads, atomically, with provenance; read
back entry for entry; refused one line per problem, naming the file."""

import datetime as dt
import math
import tomllib

import numpy as np
import pytest

from stickslip import __version__
from stickslip.core.calibration_file import (
    CONSTANT_NAMES,
    CalibratedConstant,
    Gate,
    at_sliding_tolerance,
    calibration_text,
    read_calibration,
    read_constants,
    write_calibration,
)
from stickslip.core.validation import ParameterError


def entry(name, value, **extra) -> CalibratedConstant:
    fields = dict(
        standard_error=0.1 * abs(value),
        fit="fit_" + name,
        reduced_chi2=1.07,
        rms=0.0042,
        runs=("runs/a.h5",),
    )
    fields.update(extra)
    return CalibratedConstant(name=name, value=value, **fields)


PAPER = {
    "rho_star": 0.6,
    "delta_star": 0.25,
    "A": 25.0,
    "D": 2.0,
    "eps": 0.02,
    "mu_f": 12.0,
    "q": 2.5,
}
CONSTANTS = [entry(n, v) for n, v in PAPER.items()]


def test_round_trip_of_every_field(tmp_path):
    odd = entry(
        "q",
        2.5,
        runs=('runs/with "quotes".h5', "C:\\md\\run.h5", "tab\there", "ünïcode.h5"),
        note="line one\nline two",
        standard_error=math.nan,
    )
    derived = [entry("delta_c", 0.2933, fit="fluid_branch")]
    path = write_calibration(tmp_path / "cal.toml", [*CONSTANTS[:-1], odd], derived)
    data = tomllib.loads(path.read_text())  # valid TOML
    assert data["format"] == "stickslip-calibration" and data["schema_version"] == 2
    back = read_calibration(path)
    assert list(back.constants) == list(PAPER)
    for c in CONSTANTS[:-1]:
        assert back.constants[c.name] == c
    q = back.constants["q"]
    assert q.runs == odd.runs and q.note == odd.note and math.isnan(q.standard_error)
    assert back.derived["delta_c"] == derived[0]
    assert read_constants(path) == PAPER
    assert back.provenance["package_version"] == __version__
    assert set(back.provenance) == {"package_version", "git_commit", "created"}
    created = dt.datetime.fromisoformat(back.provenance["created"])
    assert abs(dt.datetime.now(dt.UTC) - created) < dt.timedelta(minutes=5)
    assert [p.name for p in tmp_path.iterdir()] == ["cal.toml"]  # no temporary left


def test_an_existing_file_is_replaced(tmp_path):
    path = tmp_path / "cal.toml"
    write_calibration(path, CONSTANTS)
    write_calibration(path, [entry("D", 3.0)])
    assert read_constants(path) == {"D": 3.0}


def test_writing_refuses_unknown_or_repeated_constants_and_non_finite_values():
    with pytest.raises(ParameterError) as err:
        calibration_text([entry("Dee", 1.0), entry("D", 1.0), entry("D", math.inf)])
    lines = str(err.value).split("\n")
    assert len(lines) == 3
    assert "'Dee' is not one of " + ", ".join(CONSTANT_NAMES) == lines[0].split("constant ")[1]
    assert "'D' given 2 times" in lines[1] and "D value = inf" in lines[2]
    with pytest.raises(ParameterError, match="derived 'a b'"):
        calibration_text(CONSTANTS, [entry("a b", 1.0)])


HEAD = 'format = "stickslip-calibration"\nschema_version = 1\n'
BAD = {
    "missing": None,
    "not toml": "format = [unclosed\n",
    "other format": 'format = "something"\nschema_version = 1\n',
    "other version": 'format = "stickslip-calibration"\nschema_version = 7\n',
    "unknown": HEAD + "[constants.Dee]\nvalue = 1.0\n",
    "no value": HEAD + "[constants.D]\nstandard_error = 0.1\nreduced_chi2 = 1.0\nrms = 0.1\n",
    "text value": HEAD
    + '[constants.D]\nvalue = "two"\nstandard_error = 0.1\nreduced_chi2 = 1.0\nrms = 0.1\n',
}
EXPECTED = {
    "missing": "no such calibration file",
    "not toml": "not valid TOML",
    "other format": "format = 'something'; valid: 'stickslip-calibration'",
    "other version": "schema_version = 7; valid: 1, 2",
    "unknown": "unknown constant 'Dee'; valid: rho_star",
    "no value": "constants.D.value = None; valid: a number",
    "text value": "constants.D.value = 'two'; valid: a number",
}


@pytest.mark.parametrize("case", list(BAD))
def test_reading_refuses_bad_files_in_one_line_naming_the_file(tmp_path, case):
    path = tmp_path / f"{case.replace(' ', '_')}.toml"
    if BAD[case] is not None:
        path.write_text(BAD[case])
    with pytest.raises(ParameterError) as err:
        read_constants(path)
    (line,) = str(err.value).split("\n")
    assert line.startswith(f"{path}: ") and EXPECTED[case] in line, line


def test_version_2_carries_the_covariance_bounds_undetermined_constants_and_the_gate(tmp_path):
    names = ("rho_star", "delta_star", "A")
    cov = np.array([[4e-4, 1e-5, -2e-4], [1e-5, 1e-4, 0.0], [-2e-4, 0.0, 1e-3]])
    on_bound = entry("delta_star", 0.28, standard_error=math.nan, interval_95=(0.21, 0.28))
    gate = Gate(passed=False, rms=0.05, chi2=40.0, dof=12, runs=("runs/g.h5",), note="rms > 0.03")
    path = write_calibration(
        tmp_path / "cal.toml",
        [CONSTANTS[0], on_bound, CONSTANTS[2]],
        covariance=(names, cov),
        undetermined={"D": "the stationary profile misses the data"},
        gates={"pde": gate},
        sliding_tolerance=1e-2,
    )
    back = read_calibration(path)
    assert back.covariance_names == names and np.array_equal(back.covariance, cov)
    assert back.constants["delta_star"].interval_95 == (0.21, 0.28)
    assert back.undetermined == {"D": "the stationary profile misses the data"}
    assert back.gates == {"pde": gate} and back.sliding_tolerance == 1e-2
    assert read_constants(path) == {"rho_star": 0.6, "delta_star": 0.28, "A": 25.0}


def test_version_1_files_still_read(tmp_path):
    path = write_calibration(tmp_path / "cal.toml", CONSTANTS)
    text = path.read_text().replace("schema_version = 2", "schema_version = 1")
    old = tmp_path / "v1.toml"
    old.write_text("\n".join(ln for ln in text.splitlines() if "sliding_tolerance" not in ln))
    back = read_calibration(old)
    assert read_constants(old) == PAPER and back.covariance is None and not back.gates
    assert back.sliding_tolerance == 1e-9  # the MD's own convention, the only one before


def test_a_covariance_that_is_not_positive_definite_is_refused_in_one_line(tmp_path):
    names = ("rho_star", "A")
    bad = np.array([[1.0, 2.0], [2.0, 1.0]])  # eigenvalues 3 and -1
    with pytest.raises(ParameterError, match="not positive definite"):
        calibration_text(CONSTANTS, covariance=(names, bad))
    path = write_calibration(tmp_path / "cal.toml", CONSTANTS, covariance=(names, np.eye(2)))
    path.write_text(
        path.read_text().replace("[1.0, 0.0]", "[1.0, 2.0]").replace("[0.0, 1.0]", "[2.0, 1.0]")
    )
    with pytest.raises(ParameterError) as err:
        read_calibration(path)
    (line,) = str(err.value).split("\n")
    assert line.startswith(f"{path}: covariance is not positive definite"), line


def test_the_file_at_a_sliding_tolerance_is_found_by_its_record_not_its_name(tmp_path):
    fine = write_calibration(tmp_path / "a.toml", CONSTANTS, sliding_tolerance=1e-9)
    coarse = write_calibration(tmp_path / "b.toml", CONSTANTS, sliding_tolerance=1e-2)
    (tmp_path / "other.toml").write_text("[campaign]\nname = 'not a calibration'\n")
    assert at_sliding_tolerance(tmp_path, 1e-9) == fine
    assert at_sliding_tolerance(tmp_path, 0.01) == coarse
    with pytest.raises(ParameterError, match=r"sliding_tolerance = 0.001: 0 calibration files"):
        at_sliding_tolerance(tmp_path, 1e-3)
    write_calibration(tmp_path / "c.toml", CONSTANTS, sliding_tolerance=1e-2)
    with pytest.raises(ParameterError, match=r"2 calibration files .* 0.01 \(b.toml\)"):
        at_sliding_tolerance(tmp_path, 1e-2)
