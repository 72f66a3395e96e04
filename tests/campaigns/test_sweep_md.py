"""MD sweeps: each point after the first continues the sheared state of the one before
(``stickslip md --from-state``), and a sweep started again reruns nothing."""

import sys
from dataclasses import asdict

import pytest

from stickslip.analysis import load_run
from stickslip.campaigns.sweep import SweepSpec, run_sweep
from stickslip.core.validation import ParameterError


def _spec(small, cache, **changes) -> SweepSpec:
    kept = ("grains", "Lx", "ke_tol", "settle_chunk")
    settings = {k: v for k, v in asdict(small).items() if k in kept}
    base = dict(
        model="md",
        V0=(0.05, 0.1),
        kappas=(2.7,),
        direction="up",
        t_point=0.3,
        settings={**settings, "cache": str(cache)},
    )
    return SweepSpec(**{**base, **changes})


def test_md_chain_continues_the_sheared_state_and_resumes(small, small_cache, tmp_path):
    spec = _spec(small, small_cache)
    rows = run_sweep(spec, tmp_path, jobs=1, progress=False)
    assert [r["V0"] for r in rows] == [0.05, 0.1] and {r["model"] for r in rows} == {"md"}
    first, second = (load_run(tmp_path / "points" / f"{r['key']}.h5") for r in rows)
    assert second.attrs["from_state"].endswith(f"{rows[0]['key']}.h5")
    # the spring's deflection and the plate's height carry over: no jump to a preload
    assert second.series.Delta[0] == pytest.approx(first.series.Delta[-1], abs=1e-9)
    assert second.series.extra["plate_height"][0] == first.series.extra["plate_height"][-1]
    assert second.parameters["V0"] == 0.1
    mtimes = [(tmp_path / "points" / f"{r['key']}.h5").stat().st_mtime_ns for r in rows]
    again = run_sweep(spec, tmp_path, jobs=1, progress=False)
    assert [r["key"] for r in again] == [r["key"] for r in rows]
    assert mtimes == [(tmp_path / "points" / f"{r['key']}.h5").stat().st_mtime_ns for r in rows]


def test_md_options_are_checked_before_any_work(small, tmp_path, monkeypatch):
    """Needs no LAMMPS (hidden here, and the preparation made to fail the test)."""

    def forbidden(*_args, **_kwargs):
        raise AssertionError("work started despite bad input")

    monkeypatch.setitem(sys.modules, "lammps", None)
    for name in ("lammps_loader.load_lammps", "packing.load_lammps", "packing.ensure_packing"):
        monkeypatch.setattr(f"stickslip.orchestrate.{name}", forbidden)
    cache = tmp_path / "cache"
    with pytest.raises(ParameterError, match="colour = 1.0: model 'md' has no such setting"):
        _spec(small, cache, settings={"colour": 1.0})
    with pytest.raises(ParameterError, match="grains"):
        _spec(small, cache, settings={"grains": -5.0})
    with pytest.raises(ParameterError, match="model 'reduced' has no such setting"):
        _spec(small, cache, model="reduced")
    assert not any(tmp_path.iterdir())
