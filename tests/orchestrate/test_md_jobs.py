"""The MD job API (orchestrate/jobs.py): a job is a parameter object run in a process of its
own through the private worker (no command line of the package is built), continued from its
checkpoint or from another run's state, refused before anything starts, and a failure comes
back with the process's own message."""

import json
from dataclasses import asdict, replace

import pytest

from stickslip.core.validation import ParameterError
from stickslip.orchestrate import jobs
from stickslip.orchestrate.jobs import JobFailed, MDJob, SceneJob, run_job


def test_a_job_runs_in_its_own_process_and_its_file_says_so(small, small_cache, tmp_path):
    p = replace(small, t_end=0.1)
    job = MDJob(str(tmp_path / "job.h5"), asdict(p), cache=str(small_cache))
    command = jobs.command(job)
    assert command[1:3] == ["-m", jobs.WORKER] and command[3] == "md"
    assert json.loads(command[4]) == json.loads(job.to_json())
    run = run_job(job)
    assert run.complete and run.parameters["t_end"] == pytest.approx(0.1, rel=0.1)
    assert run.attrs["command"] == f"job {job.to_json()}"
    after = run_job(
        MDJob(
            str(tmp_path / "next.h5"), {"t_end": 0.05}, cache=str(small_cache), from_state=job.out
        )
    )
    assert after.attrs["from_state"] == job.out and after.parameters["kn"] == p.kn


def test_bad_jobs_are_refused_before_anything_starts(tmp_path):
    bad = MDJob(str(tmp_path / "x.h5"), {"grains": 5, "mu": -1.0}, np=0)
    with pytest.raises(ParameterError) as err:
        run_job(bad)
    assert len(err.value.problems) == 3 and not (tmp_path / "x.h5").exists()
    with pytest.raises(ParameterError, match="give one of them"):
        run_job(MDJob(str(tmp_path / "x.h5"), resume=True, from_state="y.h5"))
    with pytest.raises(ParameterError, match="job kind = 'other'"):
        jobs.from_json("other", "{}")


def test_a_failed_job_says_what_its_process_said(tmp_path):
    missing = MDJob(str(tmp_path / "none.h5"), resume=True)  # no run file to continue
    with pytest.raises(JobFailed) as err:
        run_job(missing)
    assert err.value.status == 2 and "resume" in str(err.value)
    with pytest.raises(JobFailed, match="calibration scene"):
        run_job(SceneJob("{}", str(tmp_path / "s.h5")), "calibration scene")
