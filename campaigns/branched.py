"""Branched pairs: a knob's effect on the next slip, measured from states both settings share.

Two independent runs of a chaotic granular layer differ slip by slip as much as the slips of
one run differ among themselves, so telling a knob's effect of a few per cent from the
finest setting's by independent runs takes hundreds of slips (docs/md.md, "MD: speed for
accuracy"). A paired design needs fewer, when the two settings' next slips from one state
are alike: a *reference* chain at the finest setting runs in segments of ``t_segment``, each
from the one before's final state (``--from-state``; the first from ``start``, another run's
final state), and from each segment's end a *branch* runs with only the knob changed, in
parts of ``t_branch`` then ``t_extend``, until it holds a complete slip that began after the
branch point (at most ``max_parts``). The reference's next slip from the same state is in
the chain's later segments. :mod:`stickslip.analysis.branched` pairs them.

Only knobs a saved state can take are branched
(:data:`~stickslip.orchestrate.launch.STATE_MAY_CHANGE`): the time step (``dt_factor``) and
the normal contact stiffness (``kn``; its branches step at ``dt_factor`` of their own
collision time), not the layer's size. A ``kn`` branch starts from a layer packed and sheared
at the reference's stiffness, and its next slips carry the switch (``settle`` waits out the
worst of it): they do not measure the stiffness's own slips, and choose no knob
(:data:`~stickslip.campaigns.md_answers.PAIRS_CHOOSE`).

A member (one start state) is ``ROOT/<name>/reference/segment<K>.h5`` and
``ROOT/<name>/<knob><value>/from<K>/part<J>.h5``, the branch from the end of reference
segment K. Complete runs are read, never run again; a stopped one is resumed: the same call
again goes on where it stopped.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from stickslip.analysis.branched import AFTER, PAIRED, TESTED_AS, first_slip_after, pairs
from stickslip.analysis.ensemble import join_segments
from stickslip.analysis.equivalence import (
    UNDECIDED,
    confidence_after_looks,
    paired_equivalence,
    slips_to_decide,
)
from stickslip.campaigns.backend import as_finished
from stickslip.campaigns.md_answers import DEFAULT_TOLERANCES
from stickslip.core.runformat import Run
from stickslip.core.validation import in_range, positive, raise_problems
from stickslip.orchestrate.jobs import MDJob, complete_run, complete_runs, run_or_resume
from stickslip.orchestrate.parameters import MDParameters

BRANCHABLE = ("dt_factor", "kn")
"""The knobs a branch may change: those a run from a saved state takes."""


@dataclass(frozen=True)
class BranchSpec:
    """What a branched-pairs study runs.

    Attributes
    ----------
    knob, value : str, float
        The knob the branches change (one of :data:`BRANCHABLE`) and its setting there.
    settings : mapping
        MDParameters fields the reference chain sets on its start state (``V0``, say); the
        rest come from the start run.
    t_segment : float
        Length of a reference segment, the spacing of the branch points [sqrt(d_p/g)].
    t_branch, t_extend : float
        Length of a branch's first part and of each further one [sqrt(d_p/g)].
    max_parts : int
        Parts a branch may take to reach a complete slip.
    settle : float
        How long after the branch point a slip must begin to be either side's next one
        [sqrt(d_p/g)] (default :data:`~stickslip.analysis.branched.AFTER`: past a slip under
        way at the point). A switch of ``kn`` needs longer: the layer, packed at the
        reference's stiffness, settles to the new one, and the slips it sets off meanwhile are
        not the stiffness's (docs/md.md, "Branched pairs").
    cache : str or None
        The packing cache (unused by runs from a state; kept for their jobs).
    """

    knob: str
    value: float
    settings: Mapping = field(default_factory=dict)
    t_segment: float = 80.0
    t_branch: float = 60.0
    t_extend: float = 40.0
    max_parts: int = 4
    settle: float = AFTER
    cache: str | None = None

    def __post_init__(self) -> None:
        problems = [
            positive("t_segment", self.t_segment),
            positive("t_branch", self.t_branch),
            positive("t_extend", self.t_extend),
            in_range("max_parts", self.max_parts, 1, 100),
        ]
        if self.max_parts >= 1 and self.t_branch > 0 and self.t_extend > 0:
            problems.append(in_range("settle", self.settle, 0.0, self.horizon, high_open=True))
        if self.knob not in BRANCHABLE:
            problems.append(
                f"knob = {self.knob!r} cannot be branched from a saved state; valid: "
                f"{', '.join(BRANCHABLE)}"
            )
        unknown = sorted(set(self.settings) - set(MDParameters.__dataclass_fields__))
        problems += [f"settings hold {k!r}, not an MD parameter" for k in unknown]
        problems += [
            f"settings hold {k!r}: the study sets it"
            for k in ("t_end", self.knob)
            if k in self.settings
        ]
        raise_problems(problems)

    @property
    def horizon(self) -> float:
        """The longest a branch runs, and how far after its point each side is read for the
        pair (:func:`~stickslip.analysis.branched.pairs`) [sqrt(d_p/g)]."""
        return self.t_branch + (self.max_parts - 1) * self.t_extend

    @property
    def branch_name(self) -> str:
        """The branches' folder name in a member: ``dt_factor25``."""
        return f"{self.knob}{self.value:g}"


def reference_path(member: Path, index: int) -> Path:
    return Path(member) / "reference" / f"segment{index:03d}.h5"


def branch_path(member: Path, name: str, index: int, part: int) -> Path:
    return Path(member) / name / f"from{index:03d}" / f"part{part}.h5"


def reference_segment(
    spec: BranchSpec, member: Path, start: str, index: int, ranks: int = 1
) -> Run:
    """Reference segment ``index`` of ``member`` (run, resumed or read)."""
    path = reference_path(member, index)
    before = start if index == 0 else str(reference_path(member, index - 1))
    parameters = (
        {**spec.settings, "t_end": spec.t_segment} if index == 0 else {"t_end": spec.t_segment}
    )
    job = MDJob(out=str(path), from_state=before, parameters=parameters, np=ranks, cache=spec.cache)
    return run_or_resume(job, f"{member.name} reference {index}")


def branch(spec: BranchSpec, member: Path, index: int, ranks: int = 1) -> list[Run]:
    """The branch from the end of reference segment ``index``: parts until one complete slip
    began after the branch point (:func:`~stickslip.analysis.branched.first_slip_after`), or
    ``max_parts``. Returns its parts."""
    parts: list[Run] = []
    for part in range(spec.max_parts):
        path = branch_path(member, spec.branch_name, index, part)
        before = (
            str(reference_path(member, index))
            if part == 0
            else str(branch_path(member, spec.branch_name, index, part - 1))
        )
        parameters = {"t_end": spec.t_branch if part == 0 else spec.t_extend}
        if part == 0:
            parameters[spec.knob] = spec.value
        job = MDJob(
            out=str(path), from_state=before, parameters=parameters, np=ranks, cache=spec.cache
        )
        parts.append(
            run_or_resume(job, f"{member.name} {spec.branch_name} from {index} part {part}")
        )
        if first_slip_after(join_segments(parts), spec.settle) is not None:
            break
    return parts


def run_member(
    spec: BranchSpec,
    member: str,
    start: str,
    pairs: int,
    ranks: int = 1,
    say: Callable[[str], None] = lambda text: None,
) -> int:
    """Bring ``member`` to ``pairs`` branch points: reference segments 0..pairs (and more
    until the last point's reference covers the horizon or has its slip), each branch after
    the segment that follows its point. Returns the reference segments there."""
    raise_problems([in_range("pairs", pairs, 1, 10_000)])
    member_path = Path(member)
    clock = time.perf_counter()
    reference = [reference_segment(spec, member_path, start, 0, ranks)]
    for index in range(pairs):
        reference.append(reference_segment(spec, member_path, start, index + 1, ranks))
        branch(spec, member_path, index, ranks)
        say(
            f"{member_path.name}: pair {index + 1} of {pairs} ({time.perf_counter() - clock:.0f} s)"
        )
    first = len(reference) - 1  # where the last branch point's reference goes on
    while (len(reference) - first) * spec.t_segment < spec.horizon and (
        first_slip_after(join_segments(reference[first:]), spec.settle, spec.horizon) is None
    ):
        reference.append(reference_segment(spec, member_path, start, len(reference), ranks))
    return len(reference)


def run_members(
    spec: BranchSpec,
    root: str | os.PathLike,
    starts: Mapping[str, str],
    pairs: int,
    *,
    jobs: int | None = None,
    say: Callable[[str], None] = lambda text: None,
) -> dict[str, int]:
    """Every member (name -> start run file) to ``pairs`` branch points, side by side on
    ``jobs`` processes (default one per core); returns each one's reference segments."""
    root = Path(root).resolve()
    jobs = min(jobs or os.cpu_count() or 1, len(starts))
    names = list(starts)
    work = [(spec, str(root / name), str(Path(starts[name]).resolve()), pairs, 1) for name in names]
    done = {}
    for i, future in as_finished(run_member, work, jobs=jobs, on_message=lambda i, text: say(text)):
        done[names[i]] = future.result()
    return done


def member_points(spec: BranchSpec, member: Path) -> tuple[list, dict]:
    """One member's branch points as (reference from the point, branch) runs for
    :func:`~stickslip.analysis.branched.pairs` (None where a side is missing), and the cost of
    each side: wall seconds per time unit over its complete runs, with the load average."""
    member = Path(member)
    reference = complete_runs(reference_path(member, k) for k in range(10_000))
    points = []
    branches: list[Run] = []
    for index in range(max(len(reference) - 1, 0)):
        after = reference[index + 1 : index + 2 + math.ceil(spec.horizon / spec.t_segment)]
        parts = complete_runs(
            branch_path(member, spec.branch_name, index, j) for j in range(spec.max_parts)
        )
        branches += parts
        points.append((join_segments(after), join_segments(parts) if parts else None))
    cost = {"reference": _cost(reference), spec.branch_name: _cost(branches)}
    return points, cost


def _cost(runs: list[Run]) -> dict:
    """Wall seconds per time unit of ``runs`` together, their time, and the mean load."""
    t = sum(float(r.parameters["t_end"]) for r in runs)
    wall = sum(r.wall_time_s for r in runs)
    loads = [float(r.attrs.get("load_average_mean", math.nan)) for r in runs]
    return {
        "time": t,
        "wall_s": wall,
        "s_per_time_unit": wall / t if t else math.nan,
        "load_average_mean": float(np.nanmean(loads)) if runs else math.nan,
    }


def _lag_one(differences: np.ndarray, lengths: list[int]) -> float:
    """The lag-one correlation of successive pairs' differences within each member (pooled
    over the members): near 0 when the pairs are independent, as the rule takes them."""
    a, b, start = [], [], 0
    for n in lengths:
        own = differences[start : start + n]
        a += list(own[:-1])
        b += list(own[1:])
        start += n
    return float(np.corrcoef(a, b)[0, 1]) if len(a) >= 3 else math.nan


def study_table(
    spec: BranchSpec, root: str | os.PathLike, members: list[str], looks: Iterable[int] = ()
) -> tuple[str, dict]:
    """The paired verdicts of a branched study in ``root`` (its members by name), and its
    record (every pair, the verdicts, the costs, ``looks``).

    A line per statistic: the pairs, both means, the paired relative difference and its
    interval at the default tolerance (``wait`` at the period's), the pairs' correlation, the
    pairs it would take to decide at that difference (at the next look's confidence), the
    pairs and the independent slips per setting that would admit a setting of no difference
    (the interval's half-width reaching the tolerance: the design's gain), and the lag-one
    correlation of successive differences. ``looks``: the pairs at which the study's verdicts
    were recorded before (:func:`~stickslip.analysis.branched.recorded_looks`); with this
    one's they set the intervals' confidence
    (:func:`~stickslip.analysis.equivalence.confidence_after_looks`: 90 % at one look).
    """
    reference, branched, record = [], [], {"members": {}}
    for name in members:
        points, cost = member_points(spec, Path(root) / name)
        ref, other, kept = pairs(points, spec.t_segment, spec.horizon, spec.settle)
        reference += ref
        branched += other
        record["members"][name] = {
            "points": len(points),
            "kept": kept,
            "reference": ref,
            spec.branch_name: other,
            "cost": cost,
        }
    per_member = ", ".join(f"{n}: {len(r['kept'])}" for n, r in record["members"].items())
    record["looks"] = sorted({*looks, len(reference)} - {0})  # no pairs: no verdict to look at
    confidence = confidence_after_looks(max(len(record["looks"]), 1))
    lines = [
        f"{spec.knob} = {spec.value:g} branched from the finest at {len(reference)} pairs "
        f"({per_member}; each side's first slip begun {spec.settle:g} or more after the point); "
        f"verdicts recorded at {', '.join(map(str, record['looks']))} pairs: "
        f"{100 * confidence:.3g} % intervals",
        f"| statistic | reference | branch | paired difference, {100 * confidence:.3g} % interval "
        "| verdict | r "
        "| pairs to decide it (next look) / to admit no difference "
        "| independent slips per setting to admit no difference | lag one |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    record["verdicts"] = {}
    for name in PAIRED:
        tolerance = DEFAULT_TOLERANCES[TESTED_AS[name]]
        x0 = np.array([p[name] for p in reference])
        x = np.array([p[name] for p in branched])
        if len(x) < 3:
            lines.append(f"| {name} | {len(x)} pairs: too few |")
            continue
        found = paired_equivalence(x, x0, tolerance, confidence)
        r = float(np.corrcoef(x, x0)[0, 1])
        spread = float(x0.std(ddof=1) / abs(x0.mean()))
        lag = _lag_one(x - x0, [len(m["kept"]) for m in record["members"].values()])
        later = paired_equivalence(
            x, x0, tolerance, confidence_after_looks(len(record["looks"]) + 1)
        )
        need = len(x) * later.more_slips  # running on is one more look: at its confidence
        half = (found.high - found.low) / 2.0
        need_none = len(x) * (half / tolerance) ** 2  # the pairs that admit d = 0 just
        record["verdicts"][name] = {
            **asdict(found),
            "pairs": len(x),
            "correlation": r,
            "relative_std": spread,
            "lag_one": lag,
            "pairs_to_decide": need,
            "pairs_to_admit_none": need_none,
            "independent_slips_per_setting": slips_to_decide(spread, tolerance, 0.0, confidence),
        }
        lines.append(
            f"| {name} | {x0.mean():.4g} +- {x0.std(ddof=1) / math.sqrt(len(x0)):.2g} "
            f"| {x.mean():.4g} +- {x.std(ddof=1) / math.sqrt(len(x)):.2g} "
            f"| {found.difference:+.3f} [{found.low:+.3f}, {found.high:+.3f}] against "
            f"+-{tolerance:g} | {found.verdict} | {r:.2f} | "
            f"{'-' if found.verdict != UNDECIDED else f'{need:.0f}'} / {need_none:.0f} "
            f"| {slips_to_decide(spread, tolerance, 0.0, confidence):.0f} | {lag:+.2f} |"
        )
    costs = [m["cost"] for m in record["members"].values()]
    ref_s = sum(c["reference"]["wall_s"] for c in costs) / sum(
        c["reference"]["time"] for c in costs
    )
    br = [c[spec.branch_name] for c in costs]
    br_s = sum(c["wall_s"] for c in br) / max(sum(c["time"] for c in br), 1e-300)
    record["cost_ratio"] = br_s / ref_s
    lines.append(
        f"cost: reference {ref_s:.2f} s, branch {br_s:.2f} s per time unit ({br_s / ref_s:.2f}x), "
        f"load average {np.nanmean([c['reference']['load_average_mean'] for c in costs]):.1f}"
    )
    return "\n".join(lines), record


def keep_members(
    root: str | os.PathLike, members: list[str], kept: str | os.PathLike
) -> list[Path]:
    """Copy each member's complete reference segments and branch parts to ``kept`` (the same
    layout), with the restart file of the last reference segment only: what the study's
    table reads and what the chain goes on from. Returns the files copied."""
    root, kept = Path(root), Path(kept)
    copied = []
    for name in members:
        member = root / name
        reference = []
        while complete_run(reference_path(member, len(reference))) is not None:
            reference.append(reference_path(member, len(reference)))
        sources = reference + [
            p for p in sorted(member.glob("*/from*/part*.h5")) if complete_run(p) is not None
        ]
        if reference:
            sources += sorted(member.glob(f"reference/{reference[-1].name}.*.restart"))
        for source in sources:
            target = kept / source.relative_to(root)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)
            copied.append(target)
    return copied
