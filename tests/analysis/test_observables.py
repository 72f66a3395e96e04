"""The observable registry: every entry names what the analysis computes, and every reader
(the trade studies, the scenes, the MD's answers, ``compare``, the study tables) takes its
observables from it, so that a new one is an entry there and nothing else."""

import numpy as np
import pytest

from stickslip.analysis import compare, observables
from stickslip.analysis.observables import STICK_SLIP, Observable, get
from stickslip.analysis.slips import event_values, slip_statistics
from stickslip.campaigns import md_answers, md_tradeoff, scenes, tradeoff
from stickslip.core.runformat import Run, Series


def _pulse_run(period=100.0, peak=0.1, V0=0.01, cycles=10):
    """Slips of 8 time units every ``period``, the spring's deflection falling in each."""
    t = np.linspace(0, cycles * period, 2000 * cycles + 1)
    phase = np.mod(t, period)
    V = np.where(phase < 8.0, peak * np.sin(np.pi * phase / 8.0), 0.0)
    Delta = 2.0 - np.minimum(phase, 8.0) / 8.0 + phase / period
    series = Series(t=t, x=V0 * t - Delta, V=V, sigma=-2.7 * Delta, F=2.7 * Delta, Delta=Delta)
    parameters = {"m": 20.0, "kappa": 2.7, "V0": V0, "V_tr": 1e-3, "t_end": float(t[-1])}
    return Run(model="pde", parameters=parameters, series=series, wall_time_s=1.0)


def test_every_observable_names_a_statistic_the_analysis_computes():
    run = _pulse_run()
    stats, events = slip_statistics(run), event_values(run)
    for o in observables.OBSERVABLES.values():
        assert o.mean_key in stats, o.name
        if o.per_event:
            assert o.key in events and o.sem_key in stats and o.n_key in stats, o.name
    # V_m is the mean peak velocity: its per-event value and its key, named once
    assert (get("V_m").key, get("V_m").mean_key) == ("v_max", "v_max_mean")
    assert observables.measured_by("drop_size_distribution") == "deflection_drop"
    assert set(observables.CROSSCHECK) | set(observables.TRADEOFF) <= set(observables.OBSERVABLES)


def test_the_readers_take_the_registry_s_names_keys_and_tolerances():
    assert scenes.questions() == (*observables.TRADEOFF, "dilation", "drop_size_distribution")
    assert tradeoff.SLIDING_OBSERVABLE == "sliding_stress_ratio"
    assert md_answers.DEFAULT_TOLERANCES == {
        n: o.tolerance for n, o in observables.OBSERVABLES.items() if o.tolerance is not None
    }
    assert all(n in md_answers.DEFAULT_TOLERANCES for n in observables.TRADEOFF)
    keys = [key for key, _ in compare.statistics()]
    assert keys[:2] == ["regime", "n_slips"] and "v_max_mean" in keys and "v_mean" in keys


@pytest.fixture
def toy(monkeypatch):
    """A throwaway stick-slip observable (the mean deflection at onset under another name),
    registered as one entry and measured by the trade studies."""
    entry = Observable("toy", "deflection_max", "d_p", "toy", "toy", STICK_SLIP, tolerance=0.5)
    monkeypatch.setitem(observables.OBSERVABLES, "toy", entry)
    monkeypatch.setattr(observables, "TRADEOFF", (*observables.TRADEOFF, "toy"))
    return entry


def test_a_new_observable_reaches_the_trade_studies_and_the_scenes(toy, monkeypatch, tmp_path):
    run = _pulse_run()
    stats = slip_statistics(run)
    monkeypatch.setattr(tradeoff, "time_run", lambda *args, **kwargs: run)
    answers, _ = tradeoff.run_stick_slip(
        tradeoff.Resolution("pde", "dy", 0.1), tradeoff.STICK_SLIP, tradeoff.NOISE, 1000.0
    )
    assert answers["toy"] == stats["deflection_max_mean"]
    assert answers["V_m"] == stats["v_max_mean"]
    pooled = md_tradeoff.pooled_answers([run, _pulse_run(peak=0.12)], "stick-slip")
    assert set(pooled) == set(observables.traded(STICK_SLIP)) and pooled["toy"]["n"] > 0
    # a scene may ask it, of the models that answer stick-slip questions
    assert "toy" in scenes.questions() and scenes.needs("toy") == STICK_SLIP
    path = tmp_path / "toy.toml"
    path.write_text('question = "toy"\ntolerance = 0.1\nmodel = "reduced"\n')
    assert scenes.read_scene(path).question == "toy"
    assert ("deflection_max_mean", toy) in compare.statistics()
    rows = {r["statistic"]: r for r in compare.compare_runs([run])}
    assert rows["deflection_max_mean"]["n"] == [stats["deflection_max_n"]]
