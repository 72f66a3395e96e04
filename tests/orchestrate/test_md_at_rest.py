"""The at-rest acceptance check at a small size (300 grains, Lx = 40, a layer ~7 deep), in the
default run (CI's budget holds it)."""

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.usefixtures("lammps")  # skipped without LAMMPS, failed in CI


def test_at_rest_the_plate_stays_the_stress_is_hydrostatic_and_the_layer_stuck(tmp_path):
    """Force balance of everything above a cut: P(y) = W(y) within 10 % (issue 3); the plate
    moves by less than 0.01 d_p; rho >= 0.9 in every profile."""
    cmd = [
        sys.executable,
        "-m",
        "stickslip",
        "at-rest",
        "--grains",
        "300",
        "--Lx",
        "40",
        "--t-end",
        "2",
        "--cache",
        str(tmp_path),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    report = json.loads(done.stdout)
    assert len(report["cuts"]) >= 3
    assert report["hydrostatic_max_deviation"] <= 0.10
    assert report["plate_height_drift"] < 0.01 and report["plate_x_drift"] < 0.01
    assert report["rho_layer_min"] >= 0.9
    assert report["plate_V_max"] < 1e-3  # below the V_tr the runs store
    assert done.returncode == 0
