"""A prepared packing's restart file brings back every contact's history.

A plain ``write_restart`` after a run rebuilds the ghost atoms before it copies the contact
history out of the run's last neighbour list; when an atom has moved into or out of the
ghost layer since that list was built, the ghost indices name other atoms, and the contacts
across the periodic boundary are saved under the wrong partner (restored with no history).
The preparation deck writes its packing after ``run 0`` with ``noinit`` instead (docs/md.md,
"The packing's contact history"). The packing below, still moving when it is written
(``ke_tol`` 1e-3), came back at 0.985 of its tangential force with the plain write (and the
seeds 1-5 of it at 0.9996 to 1 - 1e-7); with the fix, to round-off.
"""

import subprocess
import sys

import pytest

from stickslip.cli.md import options_for
from stickslip.core.runformat import read_run
from stickslip.orchestrate.packing import ensure_packing
from stickslip.orchestrate.parameters import MDParameters

CREEPING = MDParameters(
    grains=120, Lx=12.0, ke_tol=1e-3, settle_chunk=1.0, seed=6, V0=0.05, t_end=0.02
)


def test_a_packing_restores_every_contact_history(tmp_path, lammps):
    packing = ensure_packing(CREEPING, tmp_path / "cache")
    out = tmp_path / "run.h5"
    command = [sys.executable, "-m", "stickslip.cli", "md", *options_for(CREEPING), "--quiet"]
    command += ["--cache", str(tmp_path / "cache"), "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    run = read_run(out)
    assert run.attrs["packing_key"] == packing.key
    # written and restored at a setup from the same state: equal but for summation order
    assert run.attrs["contact_history_restored"] == pytest.approx(1.0, abs=1e-9)
