"""The time step and the contact stiffness by branched pairs: is dt = t_c/25 (or kn = 2e4) the
finest's (t_c/50, kn = 2e5) equal, slip by slip?

Two scenes, each from two states (seeds 1 and 2):

* ``paper``: the paper's point, 3000 grains, Lx = 100, kappa = 2.7, m = 20, kn = 2e5, V0 =
  0.01, from the final states of ``data/md_finite_size/Lx100`` (400 time units sheared at
  V0 = 0.03, dt = t_c/50); reference segments of 80 time units (about a period);
* ``cheap``: the trade study's base (docs/md.md, "MD: speed for accuracy"), 750 grains,
  Lx = 25, kappa = 10, V0 = 0.1, from its packings sheared for 30 time units first (past the
  preloaded spring's jump); reference segments of 15 time units.

A reference chain at dt = t_c/50 runs in segments; from each segment's end a branch at
dt = t_c/25 runs to its next complete slip (:mod:`stickslip.campaigns.branched`). The two next
slips from each shared state are a pair (:mod:`stickslip.analysis.branched`), and the
equivalence rule for pairs (:func:`stickslip.analysis.equivalence.paired_equivalence`) says,
per statistic, whether t_c/25 is admitted at the default tolerance. ``--dt-factor 35``
branches t_c/35 from the same reference chain (only the branches run); ``--dt-factor 49.9`` is
the design's control: a step 0.2 % off the reference's changes no physics, yet its
trajectories part from the reference's as chaotically as any other's, so its pairs must be
admitted or undecided about 0, never show a difference (a bias of the design would show
here). ``--kn 2e4`` branches the contact stiffness instead, at dt = t_c/50 of its own
(softer, so longer) collision time, pairing the first slips that begin ``--settle`` (default
:data:`SETTLE`'s) after the point on both sides. Resumable: the same command again reads what
finished and resumes what stopped (and runs a branch on if a longer ``--settle`` needs it).

    python studies/md_branched.py --scene paper --runs runs/md_branched --pairs 16
    python studies/md_branched.py --scene cheap --runs runs/md_branched_cheap --pairs 40
    python studies/md_branched.py --scene cheap --runs runs/md_branched_cheap --dt-factor 35
    python studies/md_branched.py --scene cheap --runs runs/md_branched_cheap --dt-factor 49.9
    python studies/md_branched.py --scene cheap --runs runs/md_branched_cheap --kn 2e4
    python studies/md_branched.py --scene paper --runs runs/md_branched --table [--json F]
    python studies/md_branched.py --runs runs/md_branched --keep data/md_branched/paper

``--keep DIR`` runs nothing: it copies the complete runs (and the last reference segment's
restart file of each member; the cheap scene's start runs without theirs) to DIR and writes
the table's record to ``data/tradeoff/md_branched_<scene>_<knob><value>.json`` (or ``--json``),
which ``stickslip scene`` reads for its knobs; a kn study's record goes to ``DIR/kn<value>.json``
instead: kn's pairs do not choose (:data:`~stickslip.campaigns.md_answers.PAIRS_CHOOSE`).
The record keeps the pairs at which verdicts were recorded (``looks``): a study run on after
an undecided verdict takes its intervals at the confidence of its looks
(:func:`~stickslip.analysis.equivalence.confidence_after_looks`), and ``--table`` reads the
looks of the record ``--keep`` would write.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from dataclasses import asdict, replace
from pathlib import Path

from stickslip.analysis.branched import AFTER, recorded_looks
from stickslip.campaigns.branched import BranchSpec, keep_members, run_members, study_table
from stickslip.campaigns.md_answers import PAIRS_CHOOSE
from stickslip.core.runformat import RunFileError, read_run
from stickslip.orchestrate.jobs import MDJob, run_job
from stickslip.orchestrate.parameters import MDParameters

ROOT = Path(__file__).resolve().parents[1]
SEEDS = (1, 2)
CHEAP = {
    "grains": 750,
    "Lx": 25.0,
    "m": 20.0,
    "kappa": 10.0,
    "preload": 0.25,
    "V_tr": 0.05,
    "V_tr_off": 0.005,
    "V0": 0.1,
    "t_end": 30.0,
}
"""The cheap scene's start runs (with ``seed``): the trade study's stick-slip scene."""

RECORD = "data/tradeoff/md_branched_{scene}_{branch}.json"
"""Where ``--keep`` writes the table's record: beside the trade tables, shipped with the package
for the knob choice (:func:`stickslip.campaigns.md_answers.choose_knobs`)."""

SCENES = {
    "paper": BranchSpec(knob="dt_factor", value=25.0, settings={"V0": 0.01}),
    "cheap": BranchSpec(
        knob="dt_factor", value=25.0, t_segment=15.0, t_branch=12.0, t_extend=8.0, max_parts=6
    ),
}
"""Each scene's study: t_c/25 branched from a t_c/50 chain."""

SETTLE = {"dt_factor": AFTER, "kn": 10.0}
"""How long after the point the next slip must begin, per knob [sqrt(d_p/g)]: past a slip under
way for the time step; for kn about one mean wait of the cheap point, since a layer switched
from kn = 2e5 to 2e4 sets off weak slips while it settles to the new stiffness: from the same
branches, the onset's paired difference is -43 % at a settle of 0.5 and -14 % at 10, the
independent trade study's -17 % (docs/md.md, "Branched pairs")."""


def starts(scene: str, runs: Path, cache: str | None) -> dict[str, str]:
    """Each member's start state: the paper scene's committed ones; the cheap scene's run
    into ``runs/seedS-start.h5`` if not there yet."""
    if scene == "paper":
        return {
            f"seed{s}": str(ROOT / f"data/md_finite_size/Lx100/seed{s}/segment001.h5")
            for s in SEEDS
        }
    found = {}
    for s in SEEDS:
        path = runs / f"seed{s}-start.h5"
        try:
            ready = read_run(path).complete
        except (RunFileError, OSError):
            ready = False
        if not ready:
            runs.mkdir(parents=True, exist_ok=True)
            parameters = asdict(MDParameters(**CHEAP, seed=s))
            run_job(MDJob(out=str(path), parameters=parameters, cache=cache), f"start {s}")
        found[f"seed{s}"] = str(path)
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", choices=sorted(SCENES), default="paper")
    parser.add_argument("--runs", required=True, help="the members' folder")
    parser.add_argument("--cache", help="the packing cache (the cheap scene's start runs)")
    parser.add_argument("--pairs", type=int, default=16, help="branch points per member")
    parser.add_argument(
        "--dt-factor",
        type=float,
        default=25.0,
        help="the branches' dt = t_c/DT_FACTOR (25: the MD's largest; the reference's is 50)",
    )
    parser.add_argument(
        "--kn",
        type=float,
        help="branch the normal contact stiffness to KN [m_p g/d_p] instead of the time step "
        "(the reference's is 2e5)",
    )
    parser.add_argument(
        "--settle",
        type=float,
        help="pair the first slips that begin this long after the point [sqrt(d_p/g)] "
        f"(default: {', '.join(f'{k} {v:g}' for k, v in SETTLE.items())})",
    )
    parser.add_argument("--table", action="store_true", help="print the pairs' table, run nothing")
    parser.add_argument("--json", help="write the pairs and verdicts here (with --table, --keep)")
    parser.add_argument("--keep", help="copy the complete runs and the record here, run nothing")
    args = parser.parse_args(argv)
    knob, value = ("dt_factor", args.dt_factor) if args.kn is None else ("kn", args.kn)
    settle = SETTLE[knob] if args.settle is None else args.settle
    spec = replace(SCENES[args.scene], knob=knob, value=value, settle=settle)
    runs = Path(args.runs).resolve()
    members = [f"seed{s}" for s in SEEDS]
    record_path = Path(
        args.json
        or (  # a knob whose pairs do not choose: its record is kept with its runs
            ROOT / RECORD.format(scene=args.scene, branch=spec.branch_name)
            if spec.knob in PAIRS_CHOOSE
            else Path(args.keep or runs) / f"{spec.branch_name}.json"
        )
    )
    if args.keep:
        copied = keep_members(runs, members, args.keep)
        for start in sorted(runs.glob("seed*-start.h5")):  # the cheap scene's, for the record
            copied.append(Path(args.keep) / start.name)
            shutil.copyfile(start, copied[-1])
        print(f"{len(copied)} files copied to {args.keep}")
        runs = Path(args.keep)
    if args.table or args.keep:
        earlier = json.loads(record_path.read_text()) if record_path.is_file() else None
        looks = recorded_looks(earlier) if earlier else []
        text, record = study_table(spec, runs, members, looks)
        print(text)
        if args.json or args.keep:
            record["scene"] = {"name": args.scene, "spec": asdict(spec), "seeds": SEEDS}
            record_path.write_text(json.dumps(record, indent=1))
        return 0
    found = starts(args.scene, runs, args.cache)
    done = run_members(spec, runs, found, args.pairs, say=lambda text: print(text, flush=True))
    print(json.dumps(done))
    return 0


if __name__ == "__main__":
    sys.exit(main())
