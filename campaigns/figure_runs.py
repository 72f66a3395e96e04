"""The runs behind the paper's figures, each from the cheapest model that answers its panel.

``ensure_figure_runs(DIR)`` makes (or reuses, keyed by what determines each) every run file
and sweep that :mod:`stickslip.analysis.figures` and :mod:`stickslip.analysis.report` read:

==========================  ===============================================================
``fig1_sliding``            PDE at V0 = 0.2, started on the stationary sliding state
``fig1a_k{kappa}_xi{xi}``   PDE at V0 = 0.2, kappa 2.7/10/20, xi = 1e-8 .. 1e-4 per step 0.01
``sweeps/kappa{kappa}``     PDE V0 sweeps 0.01 .. 0.4, up from rest and down from sliding
``fig2_{model}_V{V0}``      PDE and reduced at V0 = 0.01 and 0.1 (also Fig. 4 and the report)
``fig3_eps{eps}``           PDE at V0 = 0.001, eps = 0.02 and 0.1 (one slip)
``md_V{V0}``                MD at V0 = 0.01 and 0.1: a given file, else the repository's
                            ``data/md/md3000_V{V0}.h5``, else a small run (below)
==========================  ===============================================================

The reduced model answers none of the Fig. 1 panels (it has no stick-slip at V0 = 0.2 and
its sliding is stable down to the smallest V0, see the README), so those come from the PDE.
Without cached MD runs a small one is made: 500 grains, Lx = 50, spring preloaded to a
quarter of the plate weight; its caption says so. Each MD run is a process of its own
(``stickslip md``), as LAMMPS restores contact history only in a process's first run.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from stickslip.analysis import load_run
from stickslip.campaigns import registry
from stickslip.campaigns.sweep import SweepSpec, run_sweep
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.core.keys import content_key
from stickslip.core.paper import FIGURE_KAPPAS, FIGURE_NOISES, NOISE_RATE, NOISE_STEP
from stickslip.core.resources import kept_md_run
from stickslip.core.runformat import RunFileError, write_run

SMALL_MD = {"grains": 500, "Lx": 50.0, "preload": 0.25, "seed": 1}
MD_T_END = {0.01: 250.0, 0.1: 100.0}


def _key(recipe: dict) -> str:
    return content_key(recipe)


def _cached(path: Path, recipe: dict, make) -> Path:
    """``path`` if it holds a complete run of ``recipe``, else ``make()`` written there."""
    key = _key(recipe)
    if path.exists():
        try:
            run = load_run(path)
            if run.complete and run.attrs.get("recipe_key") == key:
                return path
        except RunFileError:
            pass
    run = make()
    run.attrs["recipe_key"] = key
    run.attrs["recipe"] = json.dumps(recipe, sort_keys=True)
    write_run(path, run)
    return path


def _continuum(model, name, folder, say, *, t_end, noise_rate=NOISE_RATE, initial=None, **physics):
    """A registered in-process model's run (from rest, or from its steady sliding)."""
    recipe = {
        "model": model,
        "t_end": t_end,
        "noise_rate": noise_rate,
        "physics": physics,
        "start": "sliding" if initial is not None else "rest",
    }

    def make():
        say(f"{model} run {name}")
        entry = registry.get(model)
        p, noise = ContinuumParameters(**physics), Noise(rate=noise_rate)
        start = None
        if initial == "sliding":
            solver = registry.get(entry.sliding_start)
            start = solver.steady_state(p, noise, solver.settings())
        return entry.run(p, noise, entry.settings(), t_end=t_end, initial=start)

    return _cached(folder / f"{name}.h5", recipe, make)


def _md(V0: float, folder: Path, given: Path | None, say) -> Path:
    path = folder / f"md_V{V0:g}.h5"
    kept = kept_md_run(f"md3000_V{V0:g}.h5")
    if given is None and kept is not None:
        given = kept
    if given is not None:
        if given.resolve() != path.resolve():
            shutil.copyfile(given, path)
        return path
    recipe = {"model": "md", "V0": V0, "t_end": MD_T_END[V0], **SMALL_MD}

    def make():
        say(f"small MD run at V0 = {V0:g} ({SMALL_MD['grains']} grains; minutes)")
        md = registry.get("md")
        p = ContinuumParameters(V0=V0)
        tmp = folder / f".md_V{V0:g}.partial.h5"
        return md.run(p, Noise(NOISE_RATE), md.settings(SMALL_MD), t_end=MD_T_END[V0], out=tmp)

    return _cached(path, recipe, make)


def ensure_figure_runs(
    folder: str | Path, md_runs: dict[float, Path] | None = None, jobs: int | None = None, say=print
) -> Path:
    """Make every run the figures need in ``folder/runs`` (reusing what is there)."""
    runs = Path(folder) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    md_runs = md_runs or {}
    _continuum("pde", "fig1_sliding", runs, say, t_end=20.0, initial="sliding", V0=0.2)
    for kappa in FIGURE_KAPPAS:
        for xi in FIGURE_NOISES:
            _continuum(
                "pde",
                f"fig1a_k{kappa:g}_xi{xi:g}",
                runs,
                say,
                t_end=150.0,
                noise_rate=xi / NOISE_STEP,
                V0=0.2,
                kappa=kappa,
            )
    for V0, t_end in ((0.01, 400.0), (0.1, 150.0)):
        for model in ("pde", "reduced"):
            _continuum(model, f"fig2_{model}_V{V0:g}", runs, say, t_end=t_end, V0=V0)
    for eps in (0.02, 0.1):
        _continuum("pde", f"fig3_eps{eps:g}", runs, say, t_end=3000.0, V0=0.001, eps=eps)
    for V0 in (0.01, 0.1):
        _md(V0, runs, md_runs.get(V0), say)
    V0s = (0.01, 0.02, 0.04, 0.07, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4)
    say("PDE V0 sweeps for Fig. 1b (three kappa, both directions; resumable)")
    spec = SweepSpec(
        model="pde", V0=V0s, kappas=FIGURE_KAPPAS, direction="both", cycles=3, t_min=800.0
    )
    run_sweep(spec, runs / "sweeps", jobs=jobs, progress=False)
    return runs
