"""The speed-for-accuracy study as cost ratios measured side by side in one run.

    python bench/tradeoff.py [--quick] [--out DIR]

Runs the study of :mod:`stickslip.campaigns.tradeoff` (``stickslip tradeoff`` writes the same rows
to ``data/tradeoff``), and prints for each stick-slip scene the cost of every resolution
relative to the PDE at its defaults (dy = 0.1, rtol 1e-5), with its error in the period and
the slip duration: the ratios hold on a noisy machine, the absolute times drift.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from stickslip.campaigns.tradeoff import QUICK, Study, continuum_tradeoff
from stickslip.core.tradetable import write_table

DEFAULT = "dy=0.1 rtol=1e-05"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the small study")
    parser.add_argument("--out", default=None, help="also write the table here (CSV)")
    args = parser.parse_args()
    rows = continuum_tradeoff(QUICK if args.quick else Study())
    if args.out:
        write_table(rows, Path(args.out))
    for scene in sorted({r["scene"] for r in rows if r["scene"].startswith("stick-slip")}):
        mine = [r for r in rows if r["scene"] == scene]
        base = next(
            (r["cost"] for r in mine if r["model"] == "pde" and r["settings"] == DEFAULT), math.nan
        )
        print(f"\n{scene}: cost relative to the PDE at {DEFAULT} ({base:.2e} s per time unit)")
        print(
            f"  {'model':<8} {'settings':<26} {'cost ratio':>10} {'period err':>11} "
            f"{'T_slip err':>11}"
        )
        settings = sorted({(r["model"], r["settings"]) for r in mine}, key=lambda k: k)
        for model, text in settings:
            pick = {
                r["observable"]: r for r in mine if (r["model"], r["settings"]) == (model, text)
            }
            cost = pick["period"]["cost"]
            print(
                f"  {model:<8} {text:<26} {cost / base:>10.3g} "
                f"{pick['period']['rel_error']:>11.2e} {pick['slip_duration']['rel_error']:>11.2e}"
            )


if __name__ == "__main__":
    main()
