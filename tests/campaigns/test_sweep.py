"""V0 sweeps: continuation into two branches, parallel chains, resume after an interrupt."""

import sys

import numpy as np
import pytest

from stickslip.campaigns import sweep
from stickslip.campaigns.sweep import SweepSpec, parse_range, run_sweep
from stickslip.cli import main
from stickslip.core.sweeptable import read_table
from stickslip.core.validation import ParameterError

SPEC = SweepSpec(model="reduced", V0=(0.01, 0.02, 0.05, 0.1), kappas=(2.7,), direction="both")


def _by(rows, direction):
    return {round(r["V0"], 6): r for r in rows if r["direction"] == direction}


def test_two_branches_show_the_coexistence_window(tmp_path):
    rows = run_sweep(SPEC, tmp_path, jobs=1, progress=False)
    up, down = _by(rows, "up"), _by(rows, "down")
    assert len(up) == len(down) == 4
    # from rest the plate stick-slips at small V0; continued down from sliding it slides on
    assert up[0.01]["regime"] == "stick-slip" and down[0.01]["regime"] == "sliding"
    assert up[0.1]["regime"] == down[0.1]["regime"] == "sliding"
    assert down[0.01]["V_m"] == pytest.approx(0.01, rel=1e-3)
    assert up[0.01]["V_m"] > 5 * 0.01
    table = read_table(tmp_path / "sweep.csv")
    assert len(table) == 8 and {r["key"] for r in table} == {r["key"] for r in rows}


def test_parallel_chains_give_the_same_table_and_show_each_point(tmp_path, capsys):
    serial = run_sweep(SPEC, tmp_path / "a", jobs=1, progress=False)
    parallel = run_sweep(SPEC, tmp_path / "b", jobs=2, progress=True)
    shown = [line for line in capsys.readouterr().err.splitlines() if line.startswith("[sweep]")]
    # one line per point as the workers finish it, counted 1..8 in the calling process
    assert [line.split()[1] for line in shown] == [f"{k}/8" for k in range(1, 9)]
    key = lambda r: (r["direction"], r["index"])  # noqa: E731
    for a, b in zip(sorted(serial, key=key), sorted(parallel, key=key), strict=True):
        assert a["key"] == b["key"] and a["regime"] == b["regime"]
        assert a["period_mean"] == pytest.approx(b["period_mean"], nan_ok=True)


def test_interrupted_sweep_resumes_without_rerunning_finished_points(tmp_path, monkeypatch):
    real = sweep._run_model
    calls = []

    def interrupted(*args):
        if len(calls) == 3:
            raise KeyboardInterrupt
        calls.append(args[1].V0)
        return real(*args)

    monkeypatch.setattr(sweep, "_run_model", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(SPEC, tmp_path, jobs=1, progress=False)
    finished = sorted((tmp_path / "points").glob("*.h5"))
    assert len(finished) == 3 and not list((tmp_path / "points").glob(".*tmp*"))
    stamps = {p: p.stat().st_mtime_ns for p in finished}

    calls.clear()
    monkeypatch.setattr(sweep, "_run_model", lambda *a: (calls.append(a[1].V0), real(*a))[1])
    rows = run_sweep(SPEC, tmp_path, jobs=1, progress=False)
    assert len(rows) == 8 and len(calls) == 8 - 3
    assert {p: p.stat().st_mtime_ns for p in finished} == stamps
    assert len(list((tmp_path / "points").glob("*.h5"))) == 8


def test_keys_follow_what_determines_a_point(tmp_path):
    a = run_sweep(SPEC, tmp_path / "a", jobs=1, progress=False)
    other = SweepSpec(model="reduced", V0=SPEC.V0, kappas=(10.0,), direction="both")
    b = run_sweep(other, tmp_path / "b", jobs=1, progress=False)
    assert not {r["key"] for r in a} & {r["key"] for r in b}


def test_ranges_and_bad_input(tmp_path, capsys):
    np.testing.assert_allclose(parse_range("0.001:0.1:3", log=True), [0.001, 0.01, 0.1])
    np.testing.assert_allclose(parse_range("0.1:0.3:3"), [0.1, 0.2, 0.3])
    with pytest.raises(ParameterError, match="START:STOP:N"):
        parse_range("0.1-0.3")
    with pytest.raises(ParameterError, match="direction"):
        SweepSpec(model="reduced", V0=(0.1,), kappas=(2.7,), direction="sideways")
    md = ["sweep", "--model", "md", "--V0", "0.01:0.1:2", "--out", str(tmp_path / "md")]
    assert main([*md, "--md", "colour=1"]) == 2
    assert "md option 'colour' is unknown" in capsys.readouterr().err
    assert main([*md, "--md", "grains=many"]) == 2
    assert "'grains=many' is not NAME=NUMBER" in capsys.readouterr().err
    assert not (tmp_path / "md").exists()
    assert main(["sweep", "--V0", "0.01:0.1:2", "--m", "-1", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()


def test_a_corrupt_point_file_is_run_again_and_only_it(tmp_path, monkeypatch):
    first = run_sweep(SPEC, tmp_path, jobs=1, progress=False)
    key = next(r["key"] for r in first if (r["direction"], r["index"]) == ("up", 1))
    victim = tmp_path / "points" / f"{key}.h5"
    victim.write_bytes(victim.read_bytes()[:1000])  # cut short, as by a crash of the disk
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "points").glob("*.h5") if p != victim}
    real, calls = sweep._run_model, []
    monkeypatch.setattr(sweep, "_run_model", lambda *a: (calls.append(a[1].V0), real(*a))[1])
    again = run_sweep(SPEC, tmp_path, jobs=1, progress=False)
    assert calls == [0.02]
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    same = lambda rows: sorted((r["key"], r["regime"], r["V_m"]) for r in rows)  # noqa: E731
    assert same(again) == same(first)


def test_bad_backend_options_are_refused_before_any_work(tmp_path, monkeypatch):
    with pytest.raises(ParameterError, match=r"jobs = 0 is outside the valid range \[1, 4096\]"):
        run_sweep(SPEC, tmp_path / "a", jobs=0)
    with pytest.raises(ParameterError, match="workers = 2 applies only to scheduler = 'local'"):
        run_sweep(SPEC, tmp_path / "b", workers=2, scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ParameterError, match="jobs = 2 sets the local process pool"):
        run_sweep(SPEC, tmp_path / "c", jobs=2, scheduler="local")
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if the extra were missing
    with pytest.raises(ParameterError, match=r"needs dask.distributed: pip install"):
        run_sweep(SPEC, tmp_path / "d", scheduler="local")
    assert list(tmp_path.iterdir()) == []
