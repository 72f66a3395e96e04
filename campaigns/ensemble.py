"""Independent MD packings run side by side, each as a chain of segments, and their slips
pooled: what ``stickslip md --seeds N`` and the MD scenes run.

A *member* is one seed of the packing: its run is a chain of segments of ``t_segment`` time
units, the first from the prepared packing, each next one with ``--from-state`` from the
one before (the plate, grains, contacts and spring carry over), so that a member can be
extended by whole segments until the statistics asked for are good enough. Every segment is
a run file ``FOLDER/seed{S}/segment{K:03d}.h5``, and the folder keeps ``ensemble.json``,
what determines its runs (the MD settings and ``t_segment``); a segment that is complete is
read, never run again, one that stopped (a checkpoint, ``complete = False``) is continued
with ``--resume``, so an ensemble started again in the same folder reruns nothing that
finished and loses at most the chunks after the last checkpoints.

Members run side by side: in a local process pool (default: one member per core), or as
tasks on a Dask cluster (``scheduler``, as the sweeps: ``"local"`` or an address). Where
there are fewer members than cores, each runs on ``cores // members`` MPI ranks (two ranks
gave 1.65x on one run, two runs side by side 2x: ranks pay only for the cores the seeds
leave idle).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from stickslip.analysis.ensemble import join_segments, pooled_statistics
from stickslip.campaigns.backend import as_finished
from stickslip.core.atomic import write_text_atomic
from stickslip.core.runformat import Run
from stickslip.core.validation import ParameterError, in_range, positive, raise_problems
from stickslip.orchestrate.jobs import MDJob, complete_runs, go_on, saved_run
from stickslip.orchestrate.parameters import MDParameters

RECORD = "ensemble.json"


@dataclass(frozen=True)
class EnsembleSpec:
    """What an ensemble runs: MD ``settings`` (MDParameters fields but ``seed`` and
    ``t_end``), the ``seeds`` of its members and the length of one segment [sqrt(d_p/g)]."""

    settings: Mapping
    seeds: tuple[int, ...]
    t_segment: float
    cache: str | None = None
    record: dict = field(init=False)

    def __post_init__(self) -> None:
        fields = {k: v for k, v in self.settings.items() if v is not None}
        problems = [positive("t_segment", self.t_segment)]
        problems += [
            f"settings hold {k!r}: the ensemble sets it" for k in ("seed", "t_end") if k in fields
        ]
        problems += [in_range("seeds", len(self.seeds), 1, 10_000)]
        if len(set(self.seeds)) != len(self.seeds):
            problems.append(f"seeds = {list(self.seeds)} repeat a seed; give distinct seeds")
        raise_problems(problems)
        for seed in (self.seeds[0], self.seeds[-1]):  # the parameters' own ranges, now
            self.parameters(seed)
        object.__setattr__(self, "record", {"settings": fields, "t_segment": self.t_segment})

    def parameters(self, seed: int) -> MDParameters:
        """One segment's parameters for the member ``seed``."""
        fields = {k: v for k, v in self.settings.items() if v is not None}
        return MDParameters(**fields, seed=int(seed), t_end=self.t_segment)


def segment_path(folder: Path, seed: int, index: int) -> Path:
    return folder / f"seed{seed}" / f"segment{index:03d}.h5"


def run_member(spec: EnsembleSpec, folder: str, seed: int, segments: int, ranks: int) -> int:
    """Run (or reuse, or resume) the first ``segments`` segments of member ``seed``; returns
    how many segments it ran (0: all were there)."""
    root = Path(folder)
    ran = 0
    for index in range(segments):
        path = segment_path(root, seed, index)
        found = saved_run(path)
        if found is not None and found.complete:
            continue
        job = MDJob(out=str(path), np=ranks, cache=spec.cache)
        if index == 0:
            job = replace(job, parameters=asdict(spec.parameters(seed)))
        else:
            before = segment_path(root, seed, index - 1)
            job = replace(job, from_state=str(before), parameters={"t_end": spec.t_segment})
        go_on(job, found, f"seed {seed}, segment {index}")
        ran += 1
    return ran


def member_runs(folder: Path, seed: int, limit: int | None = None) -> list[Run]:
    """The complete segments of member ``seed``, in order (stopping at the first gap, or
    after ``limit``)."""
    count = 1_000_000 if limit is None else limit
    return complete_runs(segment_path(folder, seed, i) for i in range(count))


def completed_segments(folder: str | os.PathLike, seeds: tuple[int, ...]) -> int:
    """How many segments every member of the ensemble in ``folder`` has complete."""
    folder = Path(folder)
    return min(len(member_runs(folder, seed)) for seed in seeds) if folder.is_dir() else 0


def keep_segments(folder: Path, seeds: tuple[int, ...], kept: Path) -> None:
    """Copy an ensemble folder's record and the segments every seed has complete, not their
    checkpoints nor a stopped segment, to ``kept``."""
    n = completed_segments(folder, seeds)
    segments = [segment_path(folder, seed, i) for seed in seeds for i in range(n)]
    for source in [folder / RECORD, *segments]:
        target = kept / source.relative_to(folder)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, target)


def _check_folder(spec: EnsembleSpec, folder: Path) -> None:
    """The folder holds this ensemble's runs or none: refuse one made with other settings."""
    record = folder / RECORD
    if record.exists():
        before = json.loads(record.read_text())
        if before != json.loads(json.dumps(spec.record)):
            raise ParameterError(
                [
                    f"folder = {str(folder)!r} holds an ensemble of other settings "
                    f"({before}); give a new folder or the same settings"
                ]
            )
    folder.mkdir(parents=True, exist_ok=True)
    write_text_atomic(record, json.dumps(spec.record, indent=1, sort_keys=True))


def ranks_per_member(members: int, cores: int | None = None) -> int:
    """MPI ranks for each member: the cores the members leave idle, shared out."""
    cores = cores or os.cpu_count() or 1
    return max(1, cores // max(members, 1))


def run_ensemble(
    spec: EnsembleSpec,
    folder: str | os.PathLike,
    segments: int,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    say: Callable[[str], None] = lambda text: None,
) -> dict[int, list[Run]]:
    """Bring every member to ``segments`` segments (reusing and resuming what is there);
    returns each member's complete segments, by seed."""
    raise_problems([in_range("segments", segments, 1, 100_000)])
    folder = Path(folder).resolve()
    _check_folder(spec, folder)
    jobs = min(jobs or os.cpu_count() or 1, len(spec.seeds))
    ranks = ranks_per_member(len(spec.seeds)) if scheduler is None else 1
    start = time.perf_counter()
    work = [(spec, str(folder), seed, segments, ranks) for seed in spec.seeds]
    backend = {"jobs": None if scheduler else jobs, "scheduler": scheduler, "workers": workers}
    ran = [future.result() for _, future in as_finished(run_member, work, **backend)]
    say(
        f"{len(spec.seeds)} seeds x {segments} segments of {spec.t_segment:g}: "
        f"{sum(ran)} segments run, {time.perf_counter() - start:.0f} s"
    )
    return {seed: member_runs(folder, seed, segments) for seed in spec.seeds}


def extend_until_slips(
    spec: EnsembleSpec,
    folder: str | os.PathLike,
    slips: int,
    *,
    max_rounds: int = 20,
    jobs: int | None = None,
    say: Callable[[str], None] = lambda text: None,
) -> tuple[list[Run], int]:
    """Extend the ensemble by one segment per member and round until its members together
    hold ``slips`` complete slips after each member's first (the preloaded spring's jump),
    or ``max_rounds`` rounds; returns each member's segments joined into one run and the
    rounds. Resumable as :func:`run_ensemble`: a finished round costs a read."""
    raise_problems(
        [in_range("slips", slips, 1, 1_000_000), in_range("max_rounds", max_rounds, 1, 100_000)]
    )
    for rounds in range(1, max_rounds + 1):
        members = run_ensemble(spec, folder, rounds, jobs=jobs, say=say)
        runs = [join_segments(segments) for segments in members.values()]
        found = pooled_statistics(runs)["slip_duration"]["n"]
        say(f"{folder}: round {rounds}, {found} slips")
        if found >= slips:
            break
    return runs, rounds
