"""Deck rendering, and the rendered decks run standalone by the lmp executable."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stickslip.orchestrate.decks import render_prepare, render_shear, write_decks
from stickslip.orchestrate.parameters import MDParameters

SMALL = {"grains": 120, "Lx": 40.0, "ke_tol": 1e-5, "settle_chunk": 1.0}
LMP = Path(sys.executable).parent / "lmp"
MPIRUN = Path(sys.executable).parent / "mpirun"


def test_decks_are_plain_lammps_with_a_scene_header_and_a_variables_block():
    p = MDParameters(V0=0.05, kappa=10.0, preload=0.2)
    for deck in (render_prepare(p), render_shear(p, "packing.restart", "files")):
        assert "{{" not in deck and "{%" not in deck
        assert deck.startswith("# ====") and "Scene:" in deck.splitlines()[1]
        block = deck.split("variables (with units)")[1].split("# derived")[0]
        block = block.split("# ------")[0]
        assignments = [ln for ln in block.splitlines() if ln.startswith("variable")]
        assert len(assignments) >= 10
        assert all("#" in ln for ln in assignments)
    shear = render_shear(p, "packing.restart", "files")
    assert re.search(r"^variable K\s+equal 1000\s", shear, re.M)  # kappa * Lx
    assert re.search(r"^variable Delta0\s+equal 0.4\s", shear, re.M)  # 0.2 m / kappa


def test_the_python_mode_leaves_the_run_to_the_orchestrator():
    p = MDParameters()
    runs = re.findall(r"^run\s+(.*)$", render_shear(p, "r", "python"), re.M)
    assert runs == ["0 post no"]  # only the step-0 check of the restored contacts
    for mode in ("files", "none"):
        assert re.search(r"^run\s+\$\{n_steps\}$", render_shear(p, "r", mode), re.M)
    with pytest.raises(ValueError, match="outputs = 'both'"):
        render_shear(p, "r", "both")


def test_write_decks_writes_both_and_leaves_no_temporary_files(tmp_path):
    paths = write_decks(MDParameters(), tmp_path / "decks")
    assert sorted(p.name for p in (tmp_path / "decks").iterdir()) == ["in.prepare", "in.shear"]
    assert all(p.read_text() for p in paths)


def test_cli_deck_writes_the_decks(tmp_path, capsys):
    from stickslip.cli import main

    assert main(["deck", "--V0", "0.1", "-o", str(tmp_path)]) == 0
    assert "variable V0          equal 0.1 " in (tmp_path / "in.shear").read_text()
    assert main(["deck", "--grains", "3", "-o", str(tmp_path / "x")]) == 2
    assert "grains = 3" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.usefixtures("lammps")  # skipped without lmp, failed with STICKSLIP_REQUIRE_LAMMPS
def test_rendered_decks_run_standalone_with_lmp_and_mpirun(tmp_path):
    p = MDParameters(V0=0.05, t_end=0.1, **SMALL)
    write_decks(p, tmp_path, outputs="files")
    subprocess.run(
        [str(LMP), "-in", "in.prepare", "-log", "log.prepare"],
        cwd=tmp_path,
        check=True,
        capture_output=True,
    )
    subprocess.run(
        [str(LMP), "-in", "in.shear", "-log", "log.shear"],
        cwd=tmp_path,
        check=True,
        capture_output=True,
    )
    t, x, V, sigma, F, Delta, h = np.loadtxt(tmp_path / "series.txt").T
    assert len(t) == p.n_steps // p.n_series + 1
    assert F == pytest.approx(p.kappa * Delta, abs=1e-12)
    assert Delta == pytest.approx(p.V0 * t - x, abs=1e-9)
    assert (tmp_path / "contacts.dump").stat().st_size > 0
    if MPIRUN.exists():
        shutil.move(tmp_path / "series.txt", tmp_path / "series.serial.txt")
        subprocess.run(
            [str(MPIRUN), "-np", "2", str(LMP), "-in", "in.shear", "-log", "log.2"],
            cwd=tmp_path,
            check=True,
            capture_output=True,
        )
        two = np.loadtxt(tmp_path / "series.txt")
        one = np.loadtxt(tmp_path / "series.serial.txt")
        assert two.shape == one.shape
        assert two[:, 1] == pytest.approx(one[:, 1], abs=1e-8)  # the plate's path
