"""Pareto plots of the trade table: relative error against cost, one figure per observable.

Each series of the table (a model and the knob varied) is one line of markers, labelled with
the knob's values, so a reader sees which setting buys how much accuracy for how much time.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

UNITS = {
    "period": "period",
    "slip_duration": "slip duration",
    "onset_stress_ratio": "onset stress ratio |sigma|/m",
    "deflection_drop": "deflection drop",
    "V_m": "V_m (peak plate velocity of a slip)",
    "sliding_stress_ratio": "steady-sliding stress ratio |sigma|/m",
}


def pareto_front(rows: list[dict]) -> list[dict]:
    """The rows no other row beats in both cost and error (cheapest first)."""
    front, best = [], math.inf
    for row in sorted(rows, key=lambda r: (r["cost"], r["rel_error"])):
        if row["rel_error"] < best:
            front.append(row)
            best = row["rel_error"]
    return front


def plot_observable(rows: list[dict], observable: str, path: str | Path) -> Path:
    """Error against cost for one observable's rows at the scene with the most of them
    (the table's other scenes hold a few resolutions each); returns the PNG's path."""
    mine = [r for r in rows if r["observable"] == observable and math.isfinite(r["rel_error"])]
    if mine:
        scenes = [r["scene"] for r in mine]
        main = max(set(scenes), key=scenes.count)
        mine = [r for r in mine if r["scene"] == main]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    series: dict[tuple[str, str], list[dict]] = {}
    for row in mine:
        series.setdefault((row["model"], row["knob"]), []).append(row)
    for (model, knob), group in sorted(series.items()):
        group.sort(key=lambda r: r["cost"])
        floor = [max(r["rel_error"], 1e-9) for r in group]
        ax.plot([r["cost"] for r in group], floor, "o-", label=f"{model}: {knob}")
        for r, e in zip(group, floor, strict=True):
            ax.annotate(
                f"{r['knob_value']:g}",
                (r["cost"], e),
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
            )
    front = pareto_front(mine)
    ax.plot(
        [r["cost"] for r in front],
        [max(r["rel_error"], 1e-9) for r in front],
        "k:",
        lw=1,
        label="Pareto front",
    )
    ax.set_xscale("log")
    ax.set_yscale("log")
    per_time = any(r["cost"] != r["wall_s"] for r in mine)  # else: seconds to an answer
    ax.set_xlabel(
        "wall seconds per simulated time unit sqrt(d_p/g)" if per_time else "wall seconds"
    )
    ax.set_ylabel("relative error")
    scene = mine[0]["scene"] if mine else ""
    ax.set_title(f"{UNITS.get(observable, observable)}: {scene}", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    path = Path(path)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_all(rows: list[dict], folder: str | Path) -> list[Path]:
    """One ``pareto_<observable>.png`` per observable in the table."""
    folder = Path(folder)
    names = sorted({r["observable"] for r in rows})
    return [plot_observable(rows, name, folder / f"pareto_{name}.png") for name in names]
