"""The process of one MD job (:mod:`stickslip.orchestrate.jobs`): ``python -m
stickslip.orchestrate._worker KIND JSON``. Not for users: campaigns start it through
:func:`stickslip.orchestrate.jobs.run_job`. Its exit status is the job's; problems go to
standard error in one line each."""

from __future__ import annotations

import sys

from stickslip.core.validation import ParameterError


def main(argv: list[str]) -> int:
    from stickslip.orchestrate import jobs

    if len(argv) != 2:
        print("usage: python -m stickslip.orchestrate._worker KIND JSON", file=sys.stderr)
        return 2
    try:
        job = jobs.from_json(*argv)
        if isinstance(job, jobs.SceneJob):
            return _scene(job)
        return jobs.execute(job, _say(job.quiet))
    except ParameterError as err:
        for line in err.problems:
            print(f"MD job: {line}", file=sys.stderr)
        return 2


def _say(quiet: bool):
    def say(text: str) -> None:
        if not quiet:
            print(text, file=sys.stderr, flush=True)

    return say


def _scene(job) -> int:
    from pathlib import Path

    from stickslip.orchestrate.calibration import run_scene_to_file, scene_from_json
    from stickslip.orchestrate.engine import LammpsError
    from stickslip.orchestrate.lammps_loader import LammpsUnavailable

    try:
        run_scene_to_file(
            scene_from_json(job.scene),
            Path(job.out),
            Path(job.cache) if job.cache else None,
            log=job.log,
        )
    except (LammpsError, LammpsUnavailable) as err:
        print(f"calibration scene: error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
