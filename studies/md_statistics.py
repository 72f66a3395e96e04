"""MD stick-slip statistics at the paper's size with at least ``--slips`` slips per scene, for
the cross-check of the theory against our MD.

Each scene (V0, kappa) is an ensemble of ``--seeds`` packings run side by side
(:mod:`stickslip.campaigns.ensemble`), extended one segment per round until the seeds
together hold ``--slips`` complete slips after each seed's first (the preloaded spring's
jump); everything is resumable (run the same command again: finished segments are read,
stopped ones resumed). The pooled statistics of every scene go to ``OUT/statistics.json``
with the MD parameters, each event's values per seed, how many slips leave the spring's
deflection below m delta_*/kappa (the paper's delta_* = 0.25; its claim for MD), the rounds
and the wall time; each finished scene's complete segment files (without their checkpoints)
are copied to ``OUT/<scene>/``, an ensemble folder that ``stickslip crosscheck --md`` reads.
``--table`` prints the statistics of ``OUT/statistics.json`` as the Markdown table of
docs/results.md and runs nothing; ``--power`` prints, per scene, what a knob series there
would take: each cross-check statistic's spread over single slips, its tolerance
(:mod:`stickslip.analysis.observables`) and the slips per setting at which the equivalence
rule could admit a setting that changes nothing
(:func:`stickslip.analysis.equivalence.slips_to_decide`), with the simulated time that many
slips take at the scene's mean period.

``--from-chain V0,KAPPA=FOLDER`` runs nothing for that scene: its members are the reference
chains of the branched study in FOLDER (:mod:`stickslip.campaigns.branched`,
``seedS/reference/segmentK.h5``, at the default step), and ``OUT/<scene>/seedS`` links to
them, an ensemble folder as the others. ``--compare FINEST`` prints, per scene and
statistic, the equivalence rule's verdict on OUT's statistics against FINEST's
(:func:`stickslip.analysis.equivalence.equivalence`, at each statistic's tolerance): are the
statistics at OUT's step those at FINEST's?

    python studies/md_statistics.py --runs runs/md_statistics --out data/md_statistics
    python studies/md_statistics.py --out data/md_statistics --table
    python studies/md_statistics.py --out data/md_statistics --power
    python studies/md_statistics.py --out data/md_statistics_dt_factor50 --dt-factor 50 \
        --from-chain 0.01,2.7=data/md_branched/paper --scene 0.01,2.7
    python studies/md_statistics.py --out data/md_statistics \
        --compare data/md_statistics_dt_factor50
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from stickslip.analysis.ensemble import pooled_statistics
from stickslip.analysis.equivalence import UNDECIDED, equivalence, slips_to_decide
from stickslip.analysis.observables import CROSSCHECK, get
from stickslip.analysis.slips import event_values
from stickslip.campaigns.crosscheck import md_runs
from stickslip.campaigns.ensemble import EnsembleSpec, extend_until_slips, keep_segments
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.core.atomic import write_text_atomic
from stickslip.core.runformat import git_commit, read_run
from stickslip.core.validation import ParameterError

# (V0, kappa): segment length [sqrt(d_p/g)], a few of the periods seen at 3000 grains, so that
# two or three rounds of two seeds hold 20 slips (V0 = 0.01 needs ~2 x 400: period ~60-75)
SCENES = {
    (0.01, 2.7): 400.0,
    (0.03, 2.7): 150.0,
    (0.1, 2.7): 100.0,
    (0.01, 10.0): 120.0,
}
PAPER_SIZE = {"grains": 3000, "Lx": 100.0, "m": 20.0, "preload": 0.25}
TABLE_ROWS = (*CROSSCHECK, "precursor_lead")
"""docs/results.md's rows: the cross-check's statistics and the precursor lead (observables
of :mod:`stickslip.analysis.observables`, under their headings)."""


def scene_folder(runs: Path, V0: float, kappa: float) -> Path:
    return runs / f"V{V0:g}_kappa{kappa:g}"


def write_record(path: Path, script: str, argv: list[str] | None, **content) -> None:
    """A study's record at ``path`` (atomically): the command that made it, the commit and
    ``content``."""
    command = " ".join(["python", script, *(sys.argv[1:] if argv is None else argv)])
    record = {"command": command, "git_commit": git_commit(), **content}
    write_text_atomic(path, json.dumps(record, indent=1))


def events_per_seed(runs: list) -> dict[str, list[list[float]]]:
    """Each per-event statistic, one list per seed (the events after each seed's first)."""
    per_run = [event_values(run) for run in runs]
    return {name: [values[name] for values in per_run] for name in per_run[0]}


def below_threshold(events: dict[str, list[list[float]]], kappa: float) -> dict:
    """How many slips (:func:`events_per_seed`) end with |Delta| below m delta_*/kappa, the
    paper's delta_*."""
    threshold = PAPER_SIZE["m"] * ContinuumParameters().delta_star / kappa
    after = [x for seed in events["deflection_min"] for x in seed]
    below = sum(bool(x < threshold) for x in after)
    return {"threshold": threshold, "below": below, "of": len(after)}


def markdown_table(scenes: dict) -> str:
    """The scenes of a statistics record as a Markdown table: each statistic's mean +- standard
    error (number of slips), the slips ending below m delta_*/kappa, the time and the cost."""
    columns = list(scenes.values())
    head = [f"V0 = {c['V0']:g}, kappa = {c['kappa']:g}" for c in columns]
    lines = ["| statistic | " + " | ".join(head) + " |", "|---" * (len(head) + 1) + "|"]
    for observable in map(get, TABLE_ROWS):
        cells = [c["statistics"][observable.key] for c in columns]
        text = [f"{s['mean']:.3g} +- {s['sem']:.2g} ({s['n']})" for s in cells]
        lines.append(f"| {observable.heading} | " + " | ".join(text) + " |")
    below = [c["below_m_delta_star_over_kappa"] for c in columns]
    text = [f"{b['below']} of {b['of']} (m delta_*/kappa = {b['threshold']:.3g})" for b in below]
    lines.append("| slips ending below m delta_*/kappa | " + " | ".join(text) + " |")
    text = [f"{c['rounds']} x {c['t_segment']:g}" for c in columns]
    lines.append("| time units per seed | " + " | ".join(text) + " |")
    text = [f"{c['md_wall_s']:.0f} s" for c in columns]
    lines.append("| MD wall time, both seeds | " + " | ".join(text) + " |")
    return "\n".join(lines)


def power_table(scenes: dict) -> str:
    """Per scene of a statistics record and cross-check statistic: the relative spread over
    single slips, the tolerance, the slips per setting the equivalence rule needs to admit a
    setting equal to the finest, and the simulated time per setting those slips take at the
    scene's mean period (module docstring)."""
    lines = [
        "| scene | statistic | spread over slips (sd/mean) | tolerance | slips per setting "
        "| time units per setting |",
        "|---" * 6 + "|",
    ]
    for name, scene in scenes.items():
        stats = scene["statistics"]
        period = stats["period"]["mean"]
        for observable in map(get, CROSSCHECK):
            entry = stats[observable.key]
            spread = entry["std"] / abs(entry["mean"])
            n = slips_to_decide(spread, observable.tolerance)
            lines.append(
                f"| {name} | {observable.heading} | {spread:.2f} | {observable.tolerance:g} "
                f"| {n:.0f} | {n * period:.0f} |"
            )
    return "\n".join(lines)


def compare_table(scenes: dict, finest: dict) -> str:
    """Per scene both records hold and cross-check statistic: the statistic in ``scenes``
    against ``finest``'s (mean +- standard error, slips), the relative difference, its 90 %
    interval against the statistic's tolerance and the verdict (undecided: with the factor of
    slips that would settle it)."""
    lines = [
        "| scene | statistic | this step | finest step | difference [90 % interval] | verdict |",
        "|---" * 6 + "|",
    ]
    for name in [n for n in scenes if n in finest]:
        for observable in map(get, CROSSCHECK):
            a, b = (record[name]["statistics"][observable.key] for record in (scenes, finest))
            found = equivalence(a["mean"], a["sem"], b["mean"], b["sem"], observable.tolerance)
            more = f" ({found.more_slips:.2g}x the slips)" if found.verdict == UNDECIDED else ""
            lines.append(
                f"| {name} | {observable.heading} | {a['mean']:.3g} +- {a['sem']:.2g} ({a['n']}) "
                f"| {b['mean']:.3g} +- {b['sem']:.2g} ({b['n']}) | {100 * found.difference:+.1f} % "
                f"[{100 * found.low:+.1f}, {100 * found.high:+.1f}] against "
                f"+-{100 * observable.tolerance:g} % | {found.verdict}{more} |"
            )
    return "\n".join(lines)


def link_chain(chain: Path, folder: Path) -> None:
    """Make ``folder`` an ensemble folder of the branched study ``chain``'s reference chains:
    ``folder/seedS`` a relative link to ``chain/seedS/reference``."""
    folder.mkdir(parents=True, exist_ok=True)
    for member in sorted(chain.glob("seed*")):
        link = folder / member.name
        if (member / "reference").is_dir() and not link.is_symlink():
            link.symlink_to(os.path.relpath(member / "reference", folder))


def chain_scenes(text: str, dt_factor: float) -> dict[tuple[float, float], Path]:
    """``--from-chain``'s ``V0,KAPPA=FOLDER`` as {(V0, kappa): FOLDER}, checked before any
    work: a scene of :data:`SCENES`, a folder holding ``seedS/reference/segment000.h5``, run
    at ``dt_factor``.

    Raises
    ------
    ParameterError
        Any of those not so, naming it.
    """
    scene, _, folder = text.partition("=")
    try:
        V0, kappa = (float(x) for x in scene.split(","))
    except ValueError:
        raise ParameterError([f"--from-chain = {text!r}: valid V0,KAPPA=FOLDER"]) from None
    if (V0, kappa) not in SCENES:
        valid = ", ".join(f"{v:g},{k:g}" for v, k in SCENES)
        raise ParameterError([f"--from-chain scene = {scene}: valid {valid}"])
    firsts = sorted(Path(folder).glob("seed*/reference/segment000.h5"))
    if not firsts:
        raise ParameterError(
            [
                f"--from-chain folder = {folder!r} holds no seedS/reference/segment000.h5: "
                "valid a branched study's folder"
            ]
        )
    found = read_run(firsts[0]).parameters["dt_factor"]
    if found != dt_factor:
        raise ParameterError(
            [f"--from-chain: the chain's dt_factor = {found:g}, not --dt-factor {dt_factor:g}"]
        )
    return {(V0, kappa): Path(folder)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("runs") / "md_statistics")
    parser.add_argument("--out", type=Path, default=Path("data") / "md_statistics")
    parser.add_argument("--slips", type=int, default=20, help="least slips per scene")
    parser.add_argument("--seeds", type=int, default=2, help="packings per scene")
    parser.add_argument("--dt-factor", type=float, default=35.0, help="dt = t_c/dt-factor")
    parser.add_argument("--max-rounds", type=int, default=20)
    parser.add_argument("--scene", default=None, help="only this scene, V0,kappa")
    parser.add_argument("--cache", default=None, help="packing cache")
    parser.add_argument("--table", action="store_true", help="print OUT's table, run nothing")
    parser.add_argument(
        "--power", action="store_true", help="print the slips a knob series needs, run nothing"
    )
    parser.add_argument(
        "--from-chain",
        metavar="V0,KAPPA=FOLDER",
        help="read that scene from a branched study's reference chains, run nothing for it",
    )
    parser.add_argument(
        "--compare", type=Path, metavar="FINEST", help="print OUT's verdicts against FINEST's"
    )
    args = parser.parse_args(argv)
    record_path = args.out / "statistics.json"
    if args.table or args.power or args.compare:
        scenes = json.loads(record_path.read_text())["scenes"]
        if args.compare:
            finest = json.loads((args.compare / "statistics.json").read_text())["scenes"]
            print(compare_table(scenes, finest))
        else:
            print(markdown_table(scenes) if args.table else power_table(scenes))
        return 0
    try:
        chains = chain_scenes(args.from_chain, args.dt_factor) if args.from_chain else {}
    except ParameterError as error:
        parser.error(str(error))
    scenes = SCENES
    if args.scene:
        V0, kappa = (float(x) for x in args.scene.split(","))
        scenes = {(V0, kappa): SCENES[(V0, kappa)]}
    say = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    results = {}
    if record_path.exists():
        results = json.loads(record_path.read_text())["scenes"]
    for (V0, kappa), t_segment in scenes.items():
        settings = {**PAPER_SIZE, "V0": V0, "kappa": kappa, "dt_factor": args.dt_factor}
        spec = EnsembleSpec(settings, tuple(range(1, args.seeds + 1)), t_segment, args.cache)
        folder = scene_folder(args.runs, V0, kappa)
        start = time.perf_counter()
        if (V0, kappa) in chains:
            folder = scene_folder(args.out, V0, kappa)
            link_chain(chains[(V0, kappa)], folder)
            runs = md_runs(folder)
            rounds = len(list((folder / "seed1").glob("segment*.h5")))
            t_segment = runs[0].parameters["t_end"] / rounds  # the chain's segments
            settings = {name: runs[0].parameters[name] for name in settings}
            settings["chain"] = str(chains[(V0, kappa)])
        else:
            runs, rounds = extend_until_slips(
                spec, folder, args.slips, max_rounds=args.max_rounds, say=say
            )
        pooled = pooled_statistics(runs)
        events = events_per_seed(runs)
        results[f"V0={V0:g} kappa={kappa:g}"] = {
            "V0": V0,
            "kappa": kappa,
            "settings": settings,
            "seeds": list(spec.seeds),
            "t_segment": t_segment,
            "rounds": rounds,
            "simulated_time_per_seed": rounds * t_segment,
            "wall_s_this_call": time.perf_counter() - start,
            "md_wall_s": sum(run.wall_time_s for run in runs),
            "dt": runs[0].parameters["dt"],
            "statistics": pooled,
            "events": events,
            "below_m_delta_star_over_kappa": below_threshold(events, kappa),
            "folder": str(folder),
            "kept": folder.name,
        }
        if (V0, kappa) not in chains:
            keep_segments(folder, spec.seeds, args.out / folder.name)
        order = [f"V0={v:g} kappa={k:g}" for v, k in SCENES]  # the tables' column order
        results = dict(sorted(results.items(), key=lambda item: order.index(item[0])))
        write_record(record_path, "studies/md_statistics.py", argv, scenes=results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
