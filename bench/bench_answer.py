"""Time to an MD answer: a 20-slip statistic at the paper's point against plain LAMMPS decks.

The answer: the stick-slip statistics at V0 = 0.01, kappa = 2.7 at the paper's size (3000
grains, Lx = 100, m = 20, the spring preloaded to a quarter of the weight) with at least
``--slips`` slips after each seed's first, as ``studies/md_statistics.py`` makes them: the
seeds (default 1 and 2) side by side, one rank each, their packings prepared once (into a
fresh cache) and shared, each seed extended by segments of ``--segment`` time units until the
seeds together hold the slips. The knobs are ``stickslip md``'s defaults
(:class:`~stickslip.orchestrate.parameters.MDParameters`; docs/md.md gives the trade study's
row that admits each) unless
``--dt-factor`` or ``--kn`` say otherwise. Printed, all measured in this one run:

(a) the answer's wall time, preparation, start-up and sampling included, against a plain
    LAMMPS deck of the same knobs (the shearing deck with only the plate's series written,
    ``lmp -in``) run from the same packings, seeds side by side, plus the same preparation
    (the aim: at most 1.05x);
(b) against a plain deck as a user would write it, dt = 1e-4 and kn = 2e5, from packings
    prepared at kn = 2e5 (preparation timed the same way; the aim: below 0.75x).

A plain deck's wall time for the answer's simulated time T is measured as its start-up plus
its cost per time unit times T (:func:`plain_wall`): the cost per time unit from a run of
``--plain-fraction`` of T (by default a third, to keep the bench short; 1 runs it all) less
one of a tenth of that, the start-up from the shorter run.
(c) the answer's wall minutes (the aim: at most 15).

With ``--committed DIR`` (default data/md_statistics) the answer's statistics are held against
the committed ones by the equivalence rule (:mod:`stickslip.analysis.equivalence`) at each
observable's tolerance (:mod:`stickslip.analysis.observables`). Every cost says how many MD
processes shared the cores (two, one per seed, in every part) and the load average before and
after is printed.

    python bench/bench_answer.py [--slips 20] [--json bench-answer.json] [--keep DIR]

``--keep DIR`` copies the answer's segments (without their checkpoints) out of the bench's
temporary folder, an ensemble folder that ``studies/md_finite_size.py --ensemble DIR`` reads.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from stickslip.analysis import observables
from stickslip.analysis.ensemble import join_segments, pooled_statistics
from stickslip.analysis.equivalence import equivalence
from stickslip.campaigns.backend import as_finished
from stickslip.campaigns.ensemble import EnsembleSpec, keep_segments, run_ensemble
from stickslip.orchestrate.decks import render_shear
from stickslip.orchestrate.packing import ensure_packing, find_packing, lmp_executable
from stickslip.orchestrate.parameters import MDParameters

POINT = {"grains": 3000, "Lx": 100.0, "m": 20.0, "preload": 0.25, "V0": 0.01, "kappa": 2.7}
USER_DECK = {"dt": 1e-4, "kn": 2.0e5}  # a plain deck as a user would write it
COMMITTED_SCENE = "V0=0.01 kappa=2.7"


def prepared(ps: list[MDParameters], cache: Path) -> float:
    """Prepare the packings of ``ps`` side by side (one process each); the wall seconds."""
    start = time.perf_counter()
    for _, future in as_finished(ensure_packing, [(p, cache) for p in ps], jobs=len(ps)):
        future.result()
    return time.perf_counter() - start


def plain_side_by_side(ps: list[MDParameters], cache: Path, work: Path) -> float:
    """Run the plain deck of each of ``ps`` from its cached packing, all at once (one rank
    each); the wall seconds until the last ends."""
    procs = []
    start = time.perf_counter()
    for i, p in enumerate(ps):
        deck = work / f"in.plain{i}"
        restart = find_packing(p, cache).restart  # prepared before
        deck.write_text(render_shear(p, str(restart), outputs="series"))
        command = [str(lmp_executable()), "-in", deck.name, "-log", f"log.plain{i}"]
        procs.append(subprocess.Popen([*command, "-screen", "none"], cwd=work))
    if any(proc.wait() != 0 for proc in procs):
        raise RuntimeError(f"a plain deck failed; its log is in {work}")
    return time.perf_counter() - start


def plain_wall(ps: list[MDParameters], t_total: float, fraction: float, cache: Path, work: Path):
    """The wall seconds of the plain decks of ``ps`` side by side for ``t_total`` time units,
    from runs of ``fraction`` and a tenth of it (module docstring): (seconds, seconds per time
    unit, time units measured on)."""
    t_long = fraction * t_total
    long = plain_side_by_side([replace(p, t_end=t_long) for p in ps], cache, work)
    short = plain_side_by_side([replace(p, t_end=0.1 * t_long) for p in ps], cache, work)
    per_tu = (long - short) / (0.9 * t_long)
    return (short - 0.1 * t_long * per_tu) + per_tu * t_total, per_tu, t_long


def answer(
    settings: dict, seeds: tuple[int, ...], segment: float, slips: int, cache: Path, runs: Path, say
) -> tuple[dict, float, float]:
    """The ensemble in rounds until ``slips`` slips: (pooled statistics, wall seconds,
    simulated time per seed)."""
    spec = EnsembleSpec(settings, seeds, segment, str(cache))
    start = time.perf_counter()
    for rounds in range(1, 50):
        members = run_ensemble(spec, runs, rounds, say=say)
        pooled = pooled_statistics([join_segments(s) for s in members.values()])
        say(f"round {rounds}: {pooled['slip_duration']['n']} slips")
        if pooled["slip_duration"]["n"] >= slips:
            break
    return pooled, time.perf_counter() - start, rounds * segment


def against_committed(pooled: dict, committed: Path) -> list[str]:
    """Each statistic of the answer against the committed one by the equivalence rule."""
    record = json.loads((committed / "statistics.json").read_text())["scenes"][COMMITTED_SCENE]
    lines = [f"against {committed} ({record['settings']}):"]
    for name in observables.CROSSCHECK:
        observable = observables.get(name)
        mine, theirs = pooled[observable.key], record["statistics"][observable.key]
        if not math.isfinite(mine["sem"]):
            lines.append(f"  {name}: no standard error from {mine['n']} slips")
            continue
        verdict = equivalence(
            mine["mean"], mine["sem"], theirs["mean"], theirs["sem"], observable.tolerance
        )
        lines.append(
            f"  {name}: {mine['mean']:.4g} +- {mine['sem']:.2g} ({mine['n']}) against "
            f"{theirs['mean']:.4g} +- {theirs['sem']:.2g} ({theirs['n']}): {verdict.text()}"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slips", type=int, default=20)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--segment", type=float, default=450.0, help="time units per round")
    parser.add_argument("--dt-factor", type=float, default=None)
    parser.add_argument("--kn", type=float, default=None)
    parser.add_argument("--plain-fraction", type=float, default=1.0 / 3.0)
    parser.add_argument("--committed", type=Path, default=Path("data") / "md_statistics")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument(
        "--keep", type=Path, default=None, help="copy the answer's segments (an ensemble folder)"
    )
    parser.add_argument("--grains", type=int, default=POINT["grains"], help="(a smoke run)")
    parser.add_argument("--Lx", type=float, default=POINT["Lx"], help="(a smoke run)")
    args = parser.parse_args(argv)
    say = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    knobs = {k: v for k, v in (("dt_factor", args.dt_factor), ("kn", args.kn)) if v is not None}
    settings = {**POINT, "grains": args.grains, "Lx": args.Lx, **knobs}
    seeds = tuple(args.seeds)
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench-answer-") as tmp:
        work = Path(tmp)
        cache, runs = work / "cache", work / "runs"
        ours = [MDParameters(**settings, seed=s, t_end=1.0) for s in seeds]
        say(f"knobs: dt = {ours[0].time_step:.4g} (t_c/{ours[0].dt_factor:g}), kn = {ours[0].kn:g}")
        prep = prepared(ours, cache)
        pooled, wall, t_seed = answer(settings, seeds, args.segment, args.slips, cache, runs, say)
        say(f"answer: {wall:.0f} s for {t_seed:g} time units per seed")
        if args.keep:
            keep_segments(runs, seeds, args.keep)
        plain, plain_per_tu, t_long = plain_wall(ours, t_seed, args.plain_fraction, cache, work)
        user = [replace(p, kn=USER_DECK["kn"], dt=USER_DECK["dt"]) for p in ours]
        shared = find_packing(user[0], cache) is not None  # the same packing as ours
        user_prep = prep if shared else prepared(user, cache)
        user_run, per_tu, _ = plain_wall(user, t_seed, args.plain_fraction, cache, work)
        user_wall = user_prep + user_run
    load_after = os.getloadavg()
    ours_total = prep + wall
    result = {
        "knobs": {"dt": ours[0].time_step, "dt_factor": ours[0].dt_factor, "kn": ours[0].kn},
        "seeds": list(seeds),
        "processes_sharing_cores": len(seeds),
        "slips": pooled["slip_duration"]["n"],
        "simulated_time_per_seed": t_seed,
        "preparation_s": prep,
        "answer_s": wall,
        "plain_same_knobs_s": prep + plain,
        "plain_same_knobs_s_per_time_unit": plain_per_tu,
        "plain_measured_on_time_units": t_long,
        "user_deck": {
            **USER_DECK,
            "preparation_s": user_prep,
            "s_per_time_unit": per_tu,
            "estimated_s": user_wall,
        },
        "ratio_same_knobs": ours_total / (prep + plain),
        "ratio_user_deck": ours_total / user_wall,
        "wall_minutes": ours_total / 60.0,
        "load_average": [load_before, load_after],
        "statistics": pooled,
    }
    print(
        f"{result['slips']} slips at V0 = 0.01, kappa = 2.7, {args.grains} grains, seeds "
        f"{list(seeds)} side by side (2 MD processes on the cores throughout), dt = "
        f"{ours[0].time_step:.4g}, kn = {ours[0].kn:g}; {t_seed:g} time units per seed\n"
        f"(a) answer {ours_total:.0f} s (preparation {prep:.0f} s) against the plain deck of "
        f"the same knobs {prep + plain:.0f} s ({plain_per_tu:.3f} s per time unit measured on "
        f"{t_long:g}): {result['ratio_same_knobs']:.3f}x (aim <= 1.05)\n"
        f"(b) against a plain deck at dt = 1e-4, kn = 2e5: {user_wall:.0f} s (preparation "
        f"{user_prep:.0f} s, {per_tu:.3f} s per time unit measured on {t_long:g}): "
        f"{result['ratio_user_deck']:.3f}x (aim < 0.75)\n"
        f"(c) {result['wall_minutes']:.1f} wall minutes (aim <= 15)\n"
        f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f}"
    )
    if args.committed and (args.committed / "statistics.json").exists():
        print("\n".join(against_committed(pooled, args.committed)))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
