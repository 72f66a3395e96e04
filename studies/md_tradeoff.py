"""Run the MD side of the speed-for-accuracy table (:mod:`stickslip.campaigns.md_tradeoff`)
and write ``md_tradeoff.csv``, ``md_tradeoff.json`` and ``md_pareto_<observable>.png``, with
the cheapest ``dt_factor`` and ``kn`` the table cannot tell from the finest in any stick-slip
statistic (what the defaults may move to)::

    python studies/md_tradeoff.py --out data/tradeoff [--quick] [--runs DIR] [--reuse]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from stickslip.analysis.tradeoff_plots import plot_observable
from stickslip.campaigns.md_answers import KNOB_SERIES, cheapest_indistinguishable
from stickslip.campaigns.md_tradeoff import (
    DEFAULT_RUNS,
    QUICK,
    Study,
    convergence_text,
    key_rows,
    md_tradeoff,
)
from stickslip.core.atomic import write_text_atomic
from stickslip.core.runformat import git_commit
from stickslip.core.tradetable import write_table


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
    args = parser.parse_args(argv)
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
        knob: cheapest_indistinguishable(stick_slip, knob, observables) for knob in KNOB_SERIES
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
    for knob, found in record["supported_defaults"].items():
        if found:
            worst = max(found["z"].values())
            print(
                f"{knob}: the cheapest setting within one combined standard error of {knob} = "
                f"{found['finest']:g} in every stick-slip statistic is {found['value']:g} "
                f"({found['cost_ratio']:.2f}x its cost; largest z {worst:.2f})"
            )
    print(
        f"\nwrote {args.out / 'md_tradeoff.csv'} ({len(rows)} rows), {json_path.name} and "
        f"{len(names)} Pareto plots in {record['provenance']['wall_s']:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
