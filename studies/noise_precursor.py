"""The continuum's noise rate fitted on the MD's slip precursor, and checked out of sample.

For the paper's constants and each calibration of ``data/calibration`` (its two sliding
tolerances), the PDE's precursor lead is measured against the noise rate at the MD's
scene V0 = 0.01, kappa = 2.7 (:func:`stickslip.campaigns.noise_fit.precursor_curve`, draws
of the constants from the file's covariance and of the noise seed), the rate whose lead is
the MD's is found with its interval (:func:`~stickslip.campaigns.noise_fit.rate_from_precursor`),
and at that rate the PDE's lead is held against the MD's at the three other scenes of
``data/md_statistics``, which the fit did not use (z with the MD's standard error and the
draws' spread). Writes ``OUT/noise_precursor.json`` and prints the table of
docs/results.md.

    python studies/noise_precursor.py --out data/calibration --jobs 2
    python studies/noise_precursor.py --out data/calibration --table
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict
from pathlib import Path

from md_statistics import write_record

from stickslip.campaigns.noise_fit import LEAD, RATES, precursor_curve, rate_from_precursor
from stickslip.core.calibration_file import at_sliding_tolerance, read_calibration

RECORD = "noise_precursor.json"
STORE = "noise_models"
"""OUT's folder of the continuum runs' estimates, kept under their content keys: the
command reruns from it in seconds."""
FIT_SCENE = (0.01, 2.7)
TOLERANCES = (1e-9, 1e-2)


def md_leads(statistics: Path) -> dict[tuple[float, float], dict]:
    """The MD's precursor lead (mean, sem, n) per scene (V0, kappa) of a statistics record."""
    scenes = json.loads(statistics.read_text())["scenes"]
    return {(s["V0"], s["kappa"]): s["statistics"][LEAD] for s in scenes.values()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calibrations", type=Path, default=Path("data") / "calibration")
    parser.add_argument("--md", type=Path, default=Path("data") / "md_statistics")
    parser.add_argument("--out", type=Path, default=Path("data") / "calibration")
    parser.add_argument("--draws", type=int, default=8)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument(
        "--max-rate",
        type=float,
        default=RATES[-1],
        help="the strongest noise tried with a calibration's constants (default "
        f"{RATES[-1]:g}, the paper's constants always; stronger noise costs more)",
    )
    parser.add_argument("--table", action="store_true", help="print OUT's table, run nothing")
    args = parser.parse_args(argv)
    if args.table:
        print(markdown(json.loads((args.out / RECORD).read_text())))
        return 0
    say = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    md = md_leads(args.md / "statistics.json")
    sets = {"paper": None}
    for tol in TOLERANCES:
        path = at_sliding_tolerance(args.calibrations, tol)
        sets[f"tol{tol:g}"] = read_calibration(path)
    start = time.perf_counter()
    path = args.out / RECORD
    before = json.loads(path.read_text()) if path.exists() else {}
    results = before.get("sets", {}) if before.get("draws") == args.draws else {}
    fitted = md[FIT_SCENE]
    for label, calibration in sets.items():
        if label in results:
            say(f"{label}: read from {path}")
            continue
        curve = precursor_curve(
            calibration,
            *FIT_SCENE,
            draws=args.draws,
            rates=RATES
            if calibration is None
            else [r for r in RATES if r <= args.max_rate * 1.001],
            stop_above=fitted["mean"] + 3 * fitted["sem"],
            jobs=args.jobs,
            store=args.out / STORE,
            say=say,
        )
        fit = rate_from_precursor(curve, fitted["mean"], fitted["sem"])
        say(f"{label}: R = {fit.value:.3g} [{fit.low:.3g}, {fit.high:.3g}] ({fit.note})")
        results[label] = {"curve": [asdict(p) for p in curve], "fit": fit.as_dict()}
        if math.isfinite(fit.value):  # a bound predicts nothing to check
            checks = [
                out_of_sample(calibration, V0, kappa, fit.value, lead, args, say)
                for (V0, kappa), lead in md.items()
                if (V0, kappa) != FIT_SCENE
            ]
            results[label] |= {"rate_checked": fit.value, "out_of_sample": checks}
        record = {
            "fit_scene": list(FIT_SCENE),
            "md": {f"{V0:g},{kappa:g}": lead for (V0, kappa), lead in md.items()},
            "draws": args.draws,
            "wall_s": before.get("wall_s", 0.0) + time.perf_counter() - start,
            "sets": results,
        }
        write_record(path, "studies/noise_precursor.py", argv, **record)
        start = time.perf_counter()
    print(markdown(json.loads(path.read_text())))
    return 0


def out_of_sample(calibration, V0: float, kappa: float, rate: float, lead: dict, args, say) -> dict:
    """The model's lead (and period, onset) at the fitted ``rate`` at a scene the fit did not
    use, against the MD's ``lead`` (z with the MD's standard error and the draws' spread)."""
    point = precursor_curve(
        calibration,
        V0,
        kappa,
        rates=(rate,),
        draws=args.draws,
        jobs=args.jobs,
        store=args.out / STORE,
    )[0]
    say(f"  at V0 = {V0:g}, kappa = {kappa:g}: {point.lead:.3g} vs the MD's {lead['mean']:.3g}")
    return {
        "V0": V0,
        "kappa": kappa,
        "md": lead["mean"],
        "md_sem": lead["sem"],
        "model": point.lead,
        "model_sd": point.lead_sd,
        "model_n": point.n,
        "z": (point.lead - lead["mean"]) / math.hypot(lead["sem"], point.lead_sd),
        "period": point.period,
        "onset_stress_ratio": point.onset_stress_ratio,
        "regimes": point.regimes,
    }


def _rate(fit: dict) -> str:
    if math.isfinite(fit["value"]):
        return f"{fit['value']:.2g} [{fit['low']:.2g}, {fit['high']:.2g}]"
    if math.isfinite(fit["low"]):
        return f"> {fit['low']:.2g}"
    return f"< {fit['high']:.2g}" if math.isfinite(fit["high"]) else "none"


def markdown(record: dict) -> str:
    """The fit and its out-of-sample checks as a Markdown table (the MD's leads last)."""
    fitted = record["md"]["{:g},{:g}".format(*record["fit_scene"])]
    others = {k: v for k, v in record["md"].items() if v is not fitted}
    lines = [
        "| constants | R fitted (68 %) | " + " | ".join(f"lead at {k} (z)" for k in others) + " |",
        "|---" * (2 + len(others)) + "|",
    ]
    for label, r in record["sets"].items():
        checks = {f"{c['V0']:g},{c['kappa']:g}": c for c in r.get("out_of_sample", [])}
        cells = [
            f"{checks[k]['model']:.3g} ({checks[k]['z']:+.1f})" if k in checks else "-"
            for k in others
        ]
        lines.append(f"| {label} | {_rate(r['fit'])} | " + " | ".join(cells) + " |")
    md = [f"{v['mean']:.3g} +- {v['sem']:.2g}" for v in others.values()]
    head = f"lead {fitted['mean']:.3g} +- {fitted['sem']:.2g}"
    lines.append(f"| MD | {head} | " + " | ".join(md) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
