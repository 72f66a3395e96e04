"""Branched pairs (campaigns/branched.py) on the small scene: a reference chain from a saved
state, a branch from each segment's end with only the time step (or the contact stiffness)
changed, and the same call again running nothing."""

from dataclasses import asdict, replace

import pytest

from stickslip.campaigns.branched import (
    BranchSpec,
    branch_path,
    keep_members,
    member_points,
    reference_path,
    run_member,
)
from stickslip.core.runformat import read_run
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.jobs import MDJob, run_job


def test_only_a_knob_a_saved_state_takes_is_branched():
    with pytest.raises(ParameterError, match="knob = 'Lx' cannot be branched"):
        BranchSpec(knob="Lx", value=20.0)
    with pytest.raises(ParameterError, match="settings hold 'dt_factor': the study sets it"):
        BranchSpec(knob="dt_factor", value=25.0, settings={"dt_factor": 30.0})
    with pytest.raises(
        ParameterError, match=r"settle = 200.0 is outside the valid range \[0, 180\)"
    ):
        BranchSpec(knob="kn", value=2e4, settle=200.0)  # past the horizon: no slip could count


def test_a_branch_starts_from_the_reference_state_with_only_the_step_changed(
    tmp_path, small, small_cache
):
    start = tmp_path / "start.h5"
    run_job(
        MDJob(out=str(start), parameters=asdict(replace(small, t_end=0.2)), cache=str(small_cache))
    )
    spec = BranchSpec(
        knob="dt_factor",
        value=25.0,
        settings={"V0": 0.02},
        t_segment=0.2,
        t_branch=0.1,
        max_parts=1,
        settle=0.0,  # within the 0.1 time units of the branch (the runs' mechanics only)
        cache=str(small_cache),
    )
    member = tmp_path / "member"
    # the last point's reference covers the horizon (0.1) with one segment: no more
    assert run_member(spec, str(member), str(start), 1) == 2
    first, point = (read_run(reference_path(member, k)) for k in (0, 1))
    branched = read_run(branch_path(member, spec.branch_name, 0, 0))
    assert first.parameters["V0"] == 0.02 and point.parameters["V0"] == 0.02
    assert branched.parameters["dt"] == pytest.approx(2.0 * point.parameters["dt"], rel=1e-12)
    assert branched.attrs["from_state"] == str(reference_path(member, 0))
    assert branched.attrs["contact_history_restored"] == pytest.approx(1.0, abs=1e-6)
    # both sides start from the point's state: the deflection carries over to both
    assert branched.series.Delta[0] == pytest.approx(first.series.Delta[-1], abs=1e-9)
    assert point.series.Delta[0] == pytest.approx(first.series.Delta[-1], abs=1e-9)
    stamps = {p: p.stat().st_mtime_ns for p in member.rglob("*.h5")}
    run_member(spec, str(member), str(start), 1)  # everything there: read, not run
    assert {p: p.stat().st_mtime_ns for p in member.rglob("*.h5")} == stamps
    points, cost = member_points(spec, member)
    assert len(points) == 1 and points[0][1] is not None
    assert cost["dt_factor25"]["time"] == pytest.approx(0.1, rel=1e-3)
    kept = keep_members(tmp_path, ["member"], tmp_path / "kept")
    names = sorted(str(p.relative_to(tmp_path / "kept")) for p in kept)
    assert [n for n in names if n.endswith(".h5")] == [
        "member/dt_factor25/from000/part0.h5",
        *(f"member/reference/segment{k:03d}.h5" for k in range(2)),
    ]
    assert [n for n in names if n.endswith(".restart")] == [
        n for n in names if n.startswith("member/reference/segment001.h5.")
    ] and len(names) == 4
    # the contact stiffness from the same point: only its branch runs, at its own t_c/50
    softer = replace(spec, knob="kn", value=5e4)
    run_member(softer, str(member), str(start), 1)
    assert {p: p.stat().st_mtime_ns for p in member.rglob("reference/*.h5")} == {
        p: t for p, t in stamps.items() if p.parent.name == "reference"
    }
    soft = read_run(branch_path(member, "kn50000", 0, 0))
    q = soft.parameters
    assert q["kn"] == 5e4 and q["kt"] == pytest.approx(q["kt_ratio"] * 5e4, rel=1e-12)
    assert q["dt"] == pytest.approx(q["collision_time"] / 50.0, rel=1e-12)
    assert q["dt"] > 1.9 * point.parameters["dt"]  # t_c ~ kn^-1/2
    # the tangential displacements carry over, pushing with the new kt: far from lost (0)
    assert 0.9 < soft.attrs["contact_history_restored"] < 1.1
    assert soft.series.Delta[0] == pytest.approx(first.series.Delta[-1], abs=1e-9)
