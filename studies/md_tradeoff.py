"""Run the MD side of the speed-for-accuracy table (:mod:`stickslip.campaigns.md_tradeoff`)
and write ``md_tradeoff.csv``, ``md_tradeoff.json`` and ``md_pareto_<observable>.png``, with
the cheapest ``dt_factor`` and ``kn`` the table cannot tell from the finest in any stick-slip
statistic (what the defaults may move to)::

    python studies/md_tradeoff.py --out data/tradeoff [--quick] [--runs DIR] [--reuse]
    python studies/md_tradeoff.py --out data/tradeoff --table   # docs/md.md's table, no runs
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

from scipy import stats

from stickslip.analysis.observables import traded
from stickslip.analysis.tradeoff_plots import plot_observable
from stickslip.campaigns.md_answers import (
    DEFAULT_TOLERANCES,
    KNOB_SERIES,
    cheapest_equivalent,
    knob_differences,
)
from stickslip.campaigns.md_tradeoff import (
    DEFAULT_RUNS,
    KNOBS,
    QUICK,
    Study,
    convergence_text,
    key_rows,
    md_tradeoff,
    replica_settings,
)
from stickslip.campaigns.tradeoff import Resolution
from stickslip.core.atomic import write_text_atomic
from stickslip.core.runformat import git_commit
from stickslip.core.tradetable import parse_settings, read_table, settings_text, write_table


def joint_differences(rows: list[dict], knob: str, observables: list[str]) -> dict[str, dict]:
    """Each coarser setting of ``knob`` against the finest in all ``observables`` at once:
    its z per observable (:func:`knob_differences`), their sum of squares ``chi2`` and the
    chance ``p`` of a sum that large from noise alone (chi^2 with one degree of freedom per
    observable; the observables share their slips, so a rough guide)."""
    out = {}
    for value, entry in knob_differences(rows, knob, observables).items():
        if value == entry["finest"]:
            continue
        chi2 = sum(z**2 for z in entry["z"].values())
        dof = len(entry["z"])
        p = float(stats.chi2.sf(chi2, dof))
        out[f"{value:g}"] = {**entry, "chi2": chi2, "dof": dof, "p": p}
    return out


def slips_of(record: dict, res: Resolution) -> int:
    """The slips of a setting's stick-slip runs (its replicas, :func:`replica_settings`)."""
    study = Study(replicas=record["replicas"])
    texts = {settings_text(s) for s in replica_settings(study, res)}
    runs = record["runs"]
    return sum(e["slips"] for e in runs if e["scene"] == "stick-slip" and e["settings"] in texts)


def markdown_table(rows: list[dict], record: dict) -> str:
    """The study as docs/md.md's Markdown table: per setting its slips, its costs and, per
    observable, value +- sem for each reference (and the seeds), else the error against the
    reference and z (:func:`~stickslip.campaigns.md_answers.knob_differences`); its columns
    are the trade studies' observables under their headings (the observable registry's,
    :func:`~stickslip.analysis.observables.traded`)."""
    observables = traded()
    cells: dict[tuple, dict] = {}
    for r in rows:
        cells.setdefault((r["knob"], r["knob_value"]), {})[r["observable"]] = r
    heads = ["setting", "slips", "cost stick-slip / sliding [s per time unit]"]
    lines = ["| " + " | ".join(heads + [o.heading for o in observables.values()]) + " |"]
    lines.append("|---" * (len(heads) + len(observables)) + "|")
    differences = {  # (knob, observable): knob_differences, each series computed once
        (k, o): knob_differences(rows, k, [o])
        for k in dict.fromkeys(k for k, _ in cells)
        for o in observables
    }
    order = sorted(cells, key=lambda kv: (KNOBS.index(kv[0]), (kv[0] != "seed") * -kv[1], kv[1]))
    for knob, value in order:
        mine = cells[(knob, value)]
        first = next(iter(mine.values()))
        res = Resolution("md", knob, value, parse_settings(first["settings"]))
        costs = [mine[o]["cost"] for o in ("period", "sliding_stress_ratio") if o in mine]
        line = [f"{knob} {value:g}", str(slips_of(record, res))]
        line.append(" / ".join(f"{c:.2f}" for c in costs))
        for observable in observables:
            r = mine.get(observable)
            entry = differences[(knob, observable)].get(value)
            if r is None:
                line.append("-")
            elif knob == "seed" or value == entry["finest"]:
                line.append(f"{r['value']:.3g} +- {r['sem']:.2g}")
            else:
                z = entry["z"][observable]
                line.append(f"{100 * r['rel_error']:.0f} % (z {z:.1f})")
        lines.append("| " + " | ".join(line) + " |")
    return "\n".join(lines)


def _jsonable(found: dict) -> dict:
    """:func:`cheapest_equivalent`'s answer as JSON data (each verdict with its text)."""
    if not found:
        return {}

    def verdicts(entry):
        return {n: {**asdict(q), "text": q.text()} for n, q in entry["equivalence"].items()}

    return {
        "value": found["value"],
        "cost_ratio": found["cost_ratio"],
        "finest": found["finest"],
        "equivalence": verdicts(found),
        "undecided": {v: verdicts(e) for v, e in found["undecided"].items()},
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("data") / "tradeoff",
        help="folder for md_tradeoff.csv, md_tradeoff.json and md_pareto_*.png "
        "(default: data/tradeoff)",
    )
    parser.add_argument(
        "--runs",
        type=Path,
        default=DEFAULT_RUNS,
        help="folder for the MD run files (default: runs/md_tradeoff)",
    )
    parser.add_argument("--cache", type=Path, default=None, help="packing cache")
    parser.add_argument("--quick", action="store_true", help="a tiny smoke version (seconds)")
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="read complete run files already in --runs with the same parameters instead of "
        "running them again (their costs are those measured when they ran)",
    )
    parser.add_argument("--jobs", type=int, default=1, help="MD runs at once (default 1)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument("--table", action="store_true", help="print OUT's table, run nothing")
    args = parser.parse_args(argv)
    if args.table:
        record = json.loads((args.out / "md_tradeoff.json").read_text())
        print(markdown_table(read_table(args.out / "md_tradeoff.csv"), record))
        return 0
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"out = {str(args.out)!r} is a file; give a folder")
    args.out.mkdir(parents=True, exist_ok=True)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    load_start, start = os.getloadavg(), time.perf_counter()
    rows, record = md_tradeoff(
        QUICK if args.quick else Study(),
        args.runs,
        cache=args.cache,
        reuse=args.reuse,
        quiet=args.quiet,
        jobs=args.jobs,
        announce=say,
    )
    record["provenance"] = {
        "command": " ".join(["python", "studies/md_tradeoff.py", *(argv or sys.argv[1:])]),
        "git_commit": git_commit(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "wall_s": time.perf_counter() - start,
        "reused_runs": args.reuse,
        "runs_wall_s": sum(e["wall_s"] for e in record["runs"]),
        "load_average_1min_start_end": [load_start[0], os.getloadavg()[0]],
        "cores": os.cpu_count(),
    }
    stick_slip = [r for r in rows if r["scene"].startswith("stick-slip")]
    observables = list(dict.fromkeys(r["observable"] for r in stick_slip))
    record["supported_defaults"] = {  # what the defaults may move to, on this evidence
        knob: _jsonable(cheapest_equivalent(stick_slip, knob, observables, DEFAULT_TOLERANCES))
        for knob in KNOB_SERIES
    }
    record["tolerances"] = {name: DEFAULT_TOLERANCES[name] for name in observables}
    record["joint_difference"] = {
        knob: joint_differences(stick_slip, knob, observables) for knob in (*KNOB_SERIES, "grains")
    }
    write_table(rows, args.out / "md_tradeoff.csv")
    json_path = write_text_atomic(args.out / "md_tradeoff.json", json.dumps(record, indent=1))
    plotted = [r for r in rows if r["rel_error"] > 0]  # the references: error 0 by definition
    names = sorted({r["observable"] for r in plotted})
    for name in names:
        plot_observable(plotted, name, args.out / f"md_pareto_{name}.png")
    for entry in record["refused"]:
        print(f"refused: {entry['knob']} = {entry['knob_value']:g}: {entry['message']}")
        if "message_as_dt" in entry:
            print(f"  (as dt = t_c/{entry['knob_value']:g}: {entry['message_as_dt']})")
    for entry in record["failed"]:
        print(f"failed, left out: {entry['scene']} {entry['settings']}: {entry['message']}")
    print(key_rows(rows))
    print(convergence_text(record))
    for knob, settings in record["joint_difference"].items():
        for value, entry in settings.items():
            print(
                f"{knob} = {value}: every stick-slip statistic against {knob} = "
                f"{entry['finest']:g}: largest z {max(entry['z'].values()):.2f}, sum of z^2 "
                f"{entry['chi2']:.2f} on {entry['dof']} (p = {entry['p']:.2g}); "
                f"{entry['cost_ratio']:.2f}x its cost"
            )
    for knob, found in record["supported_defaults"].items():
        if not found:
            continue
        print(
            f"{knob}: the cheapest setting the equivalence rule admits in every stick-slip "
            f"statistic (90 % interval inside the tolerances {record['tolerances']}) is "
            f"{found['value']:g} ({found['cost_ratio']:.2f}x)"
        )
        for value, verdicts in found["undecided"].items():
            told = ", ".join(f"{name}: {v['text']}" for name, v in verdicts.items())
            print(f"  {knob} = {value:g}: {told}")
    print(
        f"\nwrote {args.out / 'md_tradeoff.csv'} ({len(rows)} rows), {json_path.name} and "
        f"{len(names)} Pareto plots in {record['provenance']['wall_s']:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
