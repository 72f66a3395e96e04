"""MD slips against the system's length at the paper's depth: is the irregularity of the
slips a finite-size effect?

At kappa = 2.7, m = 20 and one pulling speed with well-separated slips (V0 = 0.03), the layer
at the paper's depth (30 grains per unit length, 3000 grains at Lx = 100) is run at
Lx = 50, 100, 200 and 400, each an ensemble of ``--seeds`` packings side by side extended one
segment per round until the seeds together hold the length's slips (:data:`LENGTHS`: 100 at
the shortest, 30 at the longest), at the MD's default knobs (dt = t_c/50, kn = 2e5: the
finest of the trade study, which admits nothing cheaper for every statistic).
Resumable: run the same command again and finished segments are read, stopped ones resumed.

``OUT/finite_size.json`` gets, per length, the settings, each slip's values per seed, the
pooled statistics, the rounds, the MD's wall time with the number of MD processes and the
load on the cores while it ran; each finished length's complete segments go to
``OUT/Lx<L>/`` (an ensemble folder).

    python studies/md_finite_size.py --runs runs/md_finite_size --out data/md_finite_size
    python studies/md_finite_size.py --length 50   # one length
    python studies/md_finite_size.py --runs data/md_finite_size --table
    python studies/md_finite_size.py --runs data/md_finite_size --figure FIGURES/finite_size

``--table`` runs nothing: it prints, per length found under ``--runs`` (its complete
segments, finished or not), the slips, the coefficient of variation of each slip statistic
with its bootstrap error, how many slips end with the deflection below m delta_*/kappa (the
paper's claim for its MD) and the correlation of each slip's dilation with its deflection
drop (the paper's explanation of it), and CV ~ Lx^-alpha fitted over the lengths
(:mod:`stickslip.analysis.finite_size`). A second table gives, from the segments that sampled
the surface (:mod:`stickslip.orchestrate.surface`), each slip's extent along the layer and the
grains that held the plate before it (:mod:`stickslip.analysis.surface_layer`), per length and
per unit length. ``--figure PATH`` prints the tables and draws them
(:func:`stickslip.analysis.figures.finite_size.finite_size_figure`); ``--ensemble DIR`` prints
the surface table of one ensemble folder of any scene (seeds 1 and 2).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from md_statistics import below_threshold, events_per_seed, write_record

from stickslip.analysis.ensemble import join_segments, pooled_statistics
from stickslip.analysis.figures.finite_size import finite_size_figure
from stickslip.analysis.finite_size import (
    Scaling,
    coefficient_of_variation,
    correlation,
    cv_scaling,
)
from stickslip.analysis.statistics import summarize
from stickslip.analysis.surface_layer import surface_values
from stickslip.campaigns.ensemble import (
    EnsembleSpec,
    extend_until_slips,
    keep_segments,
    member_runs,
    ranks_per_member,
)

V0, KAPPA, M, PRELOAD = 0.03, 2.7, 20.0, 0.25
GRAINS_PER_LENGTH = 30.0
"""The paper's depth: 3000 grains at Lx = 100 [grains per d_p of the box's length]."""
LENGTHS = {50.0: 100, 100.0: 60, 200.0: 40, 400.0: 30}
"""Lx [d_p] and the least slips (after each seed's first) the seeds of that length hold."""
T_SEGMENT = 200.0
"""One segment [sqrt(d_p/g)]: several periods at V0 = 0.03 (27 at Lx = 100)."""


def settings(Lx: float) -> dict:
    """The MD settings at length ``Lx`` (MDParameters fields but seed and t_end)."""
    grains = int(round(GRAINS_PER_LENGTH * Lx))
    return {"grains": grains, "Lx": Lx, "m": M, "kappa": KAPPA, "V0": V0, "preload": PRELOAD}


CV_STATISTICS = ("deflection_drop", "slip_duration", "v_max", "period")
"""The per-slip values whose spread the table follows (keys of
:func:`stickslip.analysis.slips.event_values`)."""
COMPLETE_STATISTICS = ("deflection_drop", "slip_duration", "v_max")
"""Those of complete slips, in the order of the surface values (each slip's onset known)."""


def gathered(runs: Path, seeds: tuple[int, ...]) -> dict[float, dict]:
    """Per length under ``runs`` whose seeds all have complete segments: each slip
    statistic's values per seed (``events``) and the surface values (``surface``, NaN for
    slips in segments without surface rows)."""
    found = {L: gathered_folder(runs / f"Lx{L:g}", seeds) for L in LENGTHS}
    return {L: values for L, values in found.items() if values is not None}


def gathered_folder(folder: Path, seeds: tuple[int, ...]) -> dict | None:
    """:func:`gathered` of one ensemble folder (any scene); None unless every seed has
    complete segments there."""
    members = [member_runs(folder, seed) for seed in seeds] if folder.is_dir() else []
    if not (members and all(members)):
        return None
    joined = [join_segments(m) for m in members]
    return {"events": events_per_seed(joined), "surface": surface_per_seed(joined)}


def pooled(per_seed: list[list[float]]) -> list[float]:
    """Every seed's values together."""
    return [x for seed in per_seed for x in seed]


def cv_table(found: dict[float, dict]) -> str:
    """Per length (:func:`gathered`) the slips and each statistic's CV +- its error, then
    alpha of CV ~ Lx^-alpha per statistic where two or more lengths have slips, with its z
    against no finite-size effect (0) and independent regions (1/2), from three lengths on
    the fit's chi^2, and its 95 % one-sided upper bound; and, where the holding grains were
    sampled at two lengths or more, the alpha they would give (b/2 of stuck grains ~ Lx^b,
    if averaging over them set the irregularity) with each statistic's z against it (b's
    own standard error, a tenth of alpha's here, left out)."""
    head = "| Lx | slips | " + " | ".join(f"CV of {k}" for k in CV_STATISTICS)
    head += " | ending below m delta_*/kappa | corr(dilation, drop), 95 % |"
    lines = [head, "|---" * (4 + len(CV_STATISTICS)) + "|"]
    cvs = {k: {} for k in CV_STATISTICS}
    for L, values in found.items():
        events = values["events"]
        cells = []
        for k in CV_STATISTICS:
            cv, se = coefficient_of_variation(pooled(events[k]))
            cvs[k][L] = (cv, se)
            cells.append(f"{cv:.2f} +- {se:.2f}")
        n = len(pooled(events["slip_duration"]))
        below = below_threshold(events, KAPPA)
        cells.append(f"{below['below']} of {below['of']}")
        r, low, high = correlation(pooled(events["dilation"]), pooled(events["deflection_drop"]))
        cells.append(f"{r:.2f} [{low:.2f}, {high:.2f}]")
        lines.append(f"| {L:g} | {n} | " + " | ".join(cells) + " |")
    if len(found) < 2:
        return "\n".join(lines)
    fits = {k: scaling(cvs[k], "CV") for k in CV_STATISTICS}
    cells = []
    for fit in fits.values():
        chi2 = f"; chi^2 {fit.chi2:.1f} on {fit.dof}" if fit.dof else ""
        cells.append(
            f"{fit.alpha:.2f} +- {fit.alpha_se:.2f} "
            f"(z vs 0: {fit.z_none:+.1f}, vs 1/2: {fit.z_half:+.1f}{chi2})"
        )
    lines.append("| alpha | | " + " | ".join(cells) + " | | |")
    bounds = [f"< {fit.upper_95:.2f}" for fit in fits.values()]
    lines.append("| alpha, 95 % one-sided | | " + " | ".join(bounds) + " | | |")
    stuck = surface_means(found)["plate_stuck"]
    if len(stuck) >= 2:
        held = -scaling(stuck, "stuck grains").alpha / 2
        cells = [f"z {fit.z_against(held):+.1f}" for fit in fits.values()]
        lines.append(
            f"| vs alpha = b/2 = {held:.2f} (holding grains) | | " + " | ".join(cells) + " | | |"
        )
    return "\n".join(lines)


def scaling(means: dict[float, tuple[float, float]], quantity: str) -> Scaling:
    """:func:`~stickslip.analysis.finite_size.cv_scaling` of ``{Lx: (value, error)}``."""
    return cv_scaling(list(means), *zip(*means.values(), strict=True), quantity=quantity)


def surface_per_seed(runs: list) -> dict[str, list[list[float]]]:
    """:func:`~stickslip.analysis.surface_layer.surface_values` of each seed's joined run
    (NaN for slips in segments without surface rows)."""
    per_run = [surface_values(run) for run in runs]
    return {name: [values[name] for values in per_run] for name in per_run[0]}


SURFACE_MEANS = ("slip_extent", "plate_grains", "plate_stuck", "participation")
"""The surface rows' per-slip values averaged per length."""


def surface_means(
    found: dict[float, dict], onsets: tuple[float, float] = (0.0, math.inf)
) -> dict[str, dict[float, tuple[float, float]]]:
    """Per surface value of :data:`SURFACE_MEANS`, ``{Lx: (mean, standard error)}`` over the
    slips with surface rows whose onset lies in ``onsets`` [sqrt(d_p/g)], for the lengths
    that have more than one."""
    means: dict[str, dict[float, tuple[float, float]]] = {k: {} for k in SURFACE_MEANS}
    for L, values in found.items():
        onset = pooled(values["surface"]["onset"])
        inside = [onsets[0] <= t < onsets[1] for t in onset]
        stats = {
            k: summarize(
                [x for x, keep in zip(pooled(values["surface"][k]), inside, strict=True) if keep]
            )
            for k in SURFACE_MEANS
        }
        if stats["slip_extent"].n > 1:
            for k in SURFACE_MEANS:
                means[k][L] = (stats[k].mean, stats[k].sem)
    return means


def surface_table(found: dict[float, dict]) -> str:
    """Per length (:func:`gathered`): the slips with surface rows, their extent along the
    layer, and the grains touching, stuck to and carrying the plate before a slip (mean +-
    standard error over the slips; the stuck ones per unit length beside), and the
    correlations of the stuck grains and of the extent with the slip's deflection drop; from
    two lengths on, the exponent b of each mean ~ Lx^b (the weighted log-log fit of
    :func:`~stickslip.analysis.finite_size.cv_scaling`: b = -alpha), with its standard error
    and, from three lengths on, the fit's chi^2."""
    means = surface_means(found)
    lines = [
        "| Lx | slips sampled | extent (share of Lx moving at > V/2) | grains touching | "
        "stuck | carrying (participation) | stuck per d_p | corr(stuck, drop), 95 % | "
        "corr(extent, drop), 95 % |",
        "|---" * 9 + "|",
    ]
    for L, values in found.items():
        if L not in means["plate_stuck"]:
            continue
        cells = [f"{means[k][L][0]:.3g} +- {means[k][L][1]:.2g}" for k in SURFACE_MEANS]
        stuck, stuck_se = means["plate_stuck"][L]
        cells.append(f"{stuck / L:.3f} +- {stuck_se / L:.2g}")
        drop = pooled(values["events"]["deflection_drop"])  # the same slips, in order
        for k in ("plate_stuck", "slip_extent"):
            r, low, high = correlation(pooled(values["surface"][k]), drop)
            cells.append(f"{r:.2f} [{low:.2f}, {high:.2f}]")
        n = summarize(pooled(values["surface"]["slip_extent"])).n
        lines.append(f"| {L:g} | {n} | " + " | ".join(cells) + " |")
    if len(means["plate_stuck"]) >= 2:
        fits = {k: scaling(v, k.replace("_", " ")) for k, v in means.items()}

        def cell(fit: Scaling, shift: float = 0.0) -> str:
            chi2 = f" (chi^2 {fit.chi2:.1f} on {fit.dof})" if fit.dof else ""
            return f"{-fit.alpha + shift:.2f} +- {fit.alpha_se:.2f}{chi2}"

        cells = [cell(fits[k]) for k in SURFACE_MEANS] + [cell(fits["plate_stuck"], -1.0)]
        lines.append("| b of ~ Lx^b | | " + " | ".join(cells) + " | | |")
    return "\n".join(lines)


def settling_table(found: dict[float, dict]) -> str:
    """Per length, the grains stuck to the plate per unit length and the slips' extent over
    the slips of each seed's first segment (the first :data:`T_SEGMENT` after the packing's
    preparation) against those of the later segments, with the difference in standard
    errors; then alpha of CV ~ Lx^-alpha for the complete slips' statistics and b of stuck
    grains ~ Lx^b, over the later slips alone. Whether the layer still settles under shear
    in the first segment, and whether the verdicts stand without it."""
    first = surface_means(found, (0.0, T_SEGMENT))
    later = surface_means(found, (T_SEGMENT, math.inf))
    lines = [
        "| Lx | stuck per d_p: first segment | later | z | extent: first segment | later | z |",
        "|---" * 7 + "|",
    ]
    for L in found:
        if L not in first["plate_stuck"] or L not in later["plate_stuck"]:
            continue
        cells = []
        for key, per in (("plate_stuck", L), ("slip_extent", 1.0)):
            (a, ea), (b, eb) = first[key][L], later[key][L]
            z = (a - b) / math.hypot(ea, eb)
            cells += [
                f"{a / per:.3f} +- {ea / per:.2g}",
                f"{b / per:.3f} +- {eb / per:.2g}",
                f"{z:+.1f}",
            ]
        lines.append(f"| {L:g} | " + " | ".join(cells) + " |")
    cvs: dict[str, dict[float, tuple[float, float]]] = {k: {} for k in COMPLETE_STATISTICS}
    for L, values in found.items():
        late = [t >= T_SEGMENT for t in pooled(values["surface"]["onset"])]
        for k in COMPLETE_STATISTICS:
            kept = [x for x, keep in zip(pooled(values["events"][k]), late, strict=True) if keep]
            if len(kept) >= 3:
                cvs[k][L] = coefficient_of_variation(kept)
    cells = []
    for k in COMPLETE_STATISTICS:
        if len(cvs[k]) >= 2:
            fit = scaling(cvs[k], "CV")
            counts = "/".join(f"{L:g}" for L in cvs[k])
            cells.append(f"{k}: {fit.alpha:.2f} +- {fit.alpha_se:.2f} (Lx = {counts})")
    if cells:
        lines.append("| alpha of CV, later slips | " + "; ".join(cells) + " | | | | | |")
    if len(later["plate_stuck"]) >= 2:
        fit = scaling(later["plate_stuck"], "stuck grains")
        chi2 = f" (chi^2 {fit.chi2:.1f} on {fit.dof})" if fit.dof else ""
        lengths = ", ".join(f"{L:g}" for L in later["plate_stuck"])
        lines.append(
            f"| b of stuck ~ Lx^b, later slips (Lx = {lengths}) | "
            f"{-fit.alpha:.2f} +- {fit.alpha_se:.2f}{chi2} | | | | | |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("runs") / "md_finite_size")
    parser.add_argument("--out", type=Path, default=Path("data") / "md_finite_size")
    parser.add_argument("--seeds", type=int, default=2, help="packings per length")
    parser.add_argument("--length", type=float, action="append", help="only this Lx (repeat)")
    parser.add_argument("--max-rounds", type=int, default=40)
    parser.add_argument("--cache", default=None, help="packing cache")
    parser.add_argument("--table", action="store_true", help="print the CVs, run nothing")
    parser.add_argument(
        "--ensemble", type=Path, default=None, help="print the surface table of this folder"
    )
    parser.add_argument(
        "--figure", type=Path, default=None, help="with the tables, draw PATH.png and PATH.pdf"
    )
    args = parser.parse_args(argv)
    if args.ensemble is not None:  # one ensemble folder of any scene, e.g. bench_answer's
        Lx = json.loads((args.ensemble / "ensemble.json").read_text())["settings"]["Lx"]
        print(surface_table({Lx: gathered_folder(args.ensemble, tuple(range(1, args.seeds + 1)))}))
        return 0
    if args.table or args.figure:
        found = gathered(args.runs, tuple(range(1, args.seeds + 1)))
        print(cv_table(found))
        print()
        print(surface_table(found))
        print()
        print(settling_table(found))
        if args.figure:
            for path in finite_size_figure(found, args.figure):
                print(f"wrote {path}")
        return 0
    lengths = {L: LENGTHS[L] for L in (args.length or LENGTHS)}
    say = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    record_path = args.out / "finite_size.json"
    results = json.loads(record_path.read_text())["lengths"] if record_path.exists() else {}
    seeds = tuple(range(1, args.seeds + 1))
    for Lx, slips in lengths.items():
        spec = EnsembleSpec(settings(Lx), seeds, T_SEGMENT, args.cache)
        folder = args.runs / f"Lx{Lx:g}"
        start, load_before = time.perf_counter(), os.getloadavg()[0]
        runs, rounds = extend_until_slips(spec, folder, slips, max_rounds=args.max_rounds, say=say)
        events = events_per_seed(runs)
        results[f"Lx={Lx:g}"] = {
            "Lx": Lx,
            "settings": spec.record["settings"],
            "seeds": list(seeds),
            "t_segment": T_SEGMENT,
            "rounds": rounds,
            "simulated_time_per_seed": rounds * T_SEGMENT,
            "dt": runs[0].parameters["dt"],
            "statistics": pooled_statistics(runs),
            "events": events,
            "surface": surface_per_seed(runs),
            "below_m_delta_star_over_kappa": below_threshold(events, KAPPA),
            "md_wall_s": sum(run.wall_time_s for run in runs),
            "wall_s_this_call": time.perf_counter() - start,
            "md_processes": len(seeds) * ranks_per_member(len(seeds)),
            "load_average_1min": [load_before, os.getloadavg()[0]],
            "kept": folder.name,
        }
        keep_segments(folder, seeds, args.out / folder.name)
        write_record(record_path, "studies/md_finite_size.py", argv, lengths=results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
