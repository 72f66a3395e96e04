"""Run files under faults: a full disk while writing, a writer killed mid-write, and
truncated or corrupt files, which must give one clear line, never an h5py traceback."""

import collections
import errno
import multiprocessing
import os
import queue as queue_module
import resource
import signal

import h5py
import numpy as np
import pytest

from stickslip.analysis import RunFileError, load_run
from stickslip.cli import main
from stickslip.core import runformat
from stickslip.core.runformat import (
    Profiles,
    Run,
    RunWriteError,
    Series,
    remove_temporaries,
    write_run,
)


def _run(rng, n=4000):
    """A run of realistic size: long series (chunked), small profiles and final state."""
    t = np.linspace(0.0, 400.0, n)
    V = np.abs(rng.normal(0.01, 0.02, n))
    series = Series(
        t=t,
        x=np.cumsum(V) * (t[1] - t[0]),
        V=V,
        sigma=-rng.random(n),
        F=rng.random(n),
        Delta=rng.random(n),
        extra={"phase": (V > 0.02).astype(np.int8)},
    )
    profiles = Profiles(y=-np.arange(20.0), t=t[:3], rho=rng.random((3, 20)), v=np.zeros((3, 20)))
    return Run(
        model="reduced",
        parameters={"m": 20.0, "kappa": 2.7, "V0": 0.01, "noise": None},
        series=series,
        profiles=profiles,
        seed=3,
        attrs={"command": "stickslip continuum --V0 0.01 µ", "empty": ""},
        final_state={"Delta": 1.25, "V": 0.0, "xi": np.array(0.5)},
    )


def _arrays(run: Run) -> dict:
    series = {n: getattr(run.series, n) for n in runformat.SERIES_FIELDS} | run.series.extra
    profiles = {f"profiles/{n}": getattr(run.profiles, n) for n in runformat.PROFILE_FIELDS}
    return series | profiles | {f"final_state/{n}": v for n, v in run.final_state.items()}


def _same(a: Run, b: Run) -> bool:
    """Same parameters, provenance, attributes and arrays (bit for bit)."""
    head = lambda r: (r.model, r.seed, r.created, r.git_commit, r.parameters, r.attrs)  # noqa: E731
    arrays_a, arrays_b = _arrays(a), _arrays(b)
    return (
        head(a) == head(b)
        and arrays_a.keys() == arrays_b.keys()
        and all(np.array_equal(arrays_a[n], arrays_b[n]) for n in arrays_a)
    )


def test_round_trip_keeps_strings_and_final_state(tmp_path, rng):
    run = _run(rng)
    back = load_run(write_run(tmp_path / "run.h5", run))
    assert _same(run, back)
    assert back.attrs["empty"] == "" and back.attrs["command"].endswith("µ")
    assert back.final_state["Delta"] == 1.25 and np.ndim(back.final_state["Delta"]) == 0


# ---------------------------------------------------------------- writing
def _no_space(*args):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _fill_disk_after(monkeypatch, n_datasets):
    """Make the disk 'fill up' once ``n_datasets`` datasets are written."""
    real = runformat._write_dataset
    written = []

    def write(*args):
        if len(written) == n_datasets:
            _no_space()
        written.append(args[1])
        return real(*args)

    monkeypatch.setattr(runformat, "_write_dataset", write)
    return written


def _fill_disk_at_flush(monkeypatch):
    """Make the disk refuse the bytes when they are flushed (as a disk that fills up under
    delayed allocation, or a network filesystem, reports it), after they were written."""
    tails = []

    def fsync(fd):
        tails.append(os.fstat(fd).st_size)
        _no_space()

    monkeypatch.setattr(runformat.os, "fsync", fsync)
    return tails


@pytest.mark.parametrize("where", ["partway through the datasets", "at the flush"])
def test_full_disk_leaves_nothing_and_says_so(tmp_path, monkeypatch, rng, where):
    old = write_run(tmp_path / "old.h5", _run(rng))
    before = old.read_bytes()
    if where == "at the flush":
        reached = _fill_disk_at_flush(monkeypatch)
    else:
        reached = _fill_disk_after(monkeypatch, 4)
    for path in (tmp_path / "new.h5", old):
        reached.clear()
        with pytest.raises(RunWriteError) as caught:
            write_run(path, _run(rng))
        assert caught.value.errno == errno.ENOSPC
        message = str(caught.value)
        assert "\n" not in message and str(path) in message
        assert "No space left on device" in message and "no file was left" in message
        if where == "at the flush":  # refused with the whole file written to the temporary
            assert reached[0] > 0.9 * len(before)
        else:  # refused partway, after four datasets
            assert reached == ["t", "x", "V", "sigma"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.h5"]
    assert old.read_bytes() == before  # the earlier file under that name is untouched


def test_full_disk_on_the_command_line(tmp_path, monkeypatch, capsys):
    _fill_disk_after(monkeypatch, 2)
    out = tmp_path / "run.h5"
    args = ["continuum", "--model", "reduced", "--t-end", "5", "--quiet", "--out", str(out)]
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    expected = f"{out}: cannot be written (No space left on device); no file was left"
    assert err == [f"stickslip continuum: error: {expected}"]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("fraction", [0.02, 0.3, 0.7, 0.98])
def test_writes_refused_by_the_system_midway(tmp_path, rng, fraction):
    """A real refusal by the system: a file-size limit for this process (EFBIG past it),
    which cuts the write off partway as a full disk would."""
    run = _run(rng)
    size = write_run(tmp_path / "full.h5", run).stat().st_size
    (tmp_path / "full.h5").unlink()
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (int(fraction * size), hard))
    try:
        with pytest.raises(RunWriteError, match="File too large") as caught:
            write_run(tmp_path / "run.h5", run)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    assert caught.value.errno == errno.EFBIG and "\n" not in str(caught.value)
    assert list(tmp_path.iterdir()) == []
    assert _same(run, load_run(write_run(tmp_path / "run.h5", run)))


def _killed_writer(path):
    def die(*args):
        os.kill(os.getpid(), signal.SIGKILL)

    runformat.os.fsync = die  # in this child process only: killed with its bytes written
    write_run(path, Run(model="pde", parameters={}, series=_run(np.random.default_rng(0)).series))


def test_writer_killed_mid_write_leaves_only_a_temporary(tmp_path):
    keep = tmp_path / "keep.h5"
    keep.write_bytes(b"not touched")
    child = multiprocessing.get_context("fork").Process(
        target=_killed_writer, args=(tmp_path / "run.h5",)
    )
    child.start()
    child.join(30)
    assert child.exitcode == -signal.SIGKILL
    left = sorted(p.name for p in tmp_path.iterdir())
    assert "run.h5" not in left and len(left) == 2 and left[0].startswith(".run.h5.tmp-")
    assert [p.name for p in remove_temporaries(tmp_path)] == [left[0]]
    assert [p.name for p in tmp_path.iterdir()] == ["keep.h5"]


# ---------------------------------------------------------------- reading
def _rewrite(good, path, change):
    path.write_bytes(good.read_bytes())
    with h5py.File(path, "a") as h5:
        change(h5)


def _replace_with_scalar(h5, name):
    del h5[name]
    h5[name] = 1.0


CORRUPTIONS = {
    "random bytes": lambda good, path, rng: path.write_bytes(rng.bytes(4096)),
    "HDF5 signature, then garbage": lambda good, path, rng: path.write_bytes(
        good.read_bytes()[:8] + rng.bytes(4088)
    ),
    "empty": lambda good, path, rng: path.write_bytes(b""),
    "cut after the signature": lambda good, path, rng: path.write_bytes(good.read_bytes()[:8]),
    "cut at 40 %": lambda good, path, rng: path.write_bytes(
        good.read_bytes()[: int(0.4 * good.stat().st_size)]
    ),
    "last byte missing": lambda good, path, rng: path.write_bytes(good.read_bytes()[:-1]),
    "valid HDF5, no datasets": lambda good, path, rng: _rewrite(
        good, path, lambda h5: [h5.pop(n) for n in ("series", "parameters", "profiles")]
    ),
    "wrong schema version": lambda good, path, rng: _rewrite(
        good, path, lambda h5: h5.attrs.modify("schema_version", 99)
    ),
    "no schema version": lambda good, path, rng: _rewrite(
        good, path, lambda h5: h5.attrs.__delitem__("schema_version")
    ),
    "scalar series": lambda good, path, rng: _rewrite(
        good, path, lambda h5: _replace_with_scalar(h5, "series/t")
    ),
    "final state not a group": lambda good, path, rng: _rewrite(
        good, path, lambda h5: _replace_with_scalar(h5, "final_state")
    ),
    "parameters not JSON": lambda good, path, rng: _rewrite(
        good, path, lambda h5: h5.attrs.modify("parameters_json", "{m: 20")
    ),
    "seed not a number": lambda good, path, rng: _rewrite(
        good, path, lambda h5: h5.attrs.__setitem__("seed", "three")
    ),
}
EXPECTED = {
    "wrong schema version": "schema version 99, this stickslip reads 1, 2",
    "no schema version": "schema version None, this stickslip reads 1, 2",
    "valid HDF5, no datasets": "missing datasets series/t, series/x",
}


@pytest.mark.parametrize("name", CORRUPTIONS)
def test_corrupt_files_give_one_clear_line(tmp_path, rng, capsys, name):
    good = write_run(tmp_path / "good.h5", _run(rng))
    bad = tmp_path / "bad.h5"
    CORRUPTIONS[name](good, bad, rng)
    with pytest.raises(RunFileError) as caught:
        load_run(bad)
    message = str(caught.value)
    assert message.startswith(f"{bad}: ") and "\n" not in message
    assert EXPECTED.get(name, "") in message
    chained = caught.value.__cause__ or (
        None if caught.value.__suppress_context__ else caught.value.__context__
    )
    assert chained is None  # no h5py traceback shown with it
    assert main(["analyze", str(bad)]) == 2
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [f"stickslip analyze: error: {message}"]
    assert captured.out == ""


def _flip_bytes(data, seed, trials, queue):
    """Child process: load ``trials`` copies of ``data`` with 1-16 random bytes changed."""
    rng = np.random.default_rng(seed)
    reference = load_run(data)
    path = data.with_name("flipped.h5")
    outcomes = collections.Counter()
    for _ in range(trials):
        content = bytearray(data.read_bytes())
        for _ in range(rng.integers(1, 17)):
            content[rng.integers(len(content))] = rng.integers(256)
        path.write_bytes(bytes(content))
        try:
            run = load_run(path)
        except RunFileError as err:
            outcomes["RunFileError" + (" over several lines" if "\n" in str(err) else "")] += 1
        except Exception as err:  # what the test looks for
            outcomes[f"{type(err).__name__}: {err}"] += 1
        else:
            outcomes["read, same data" if _same(reference, run) else "read, DATA CHANGED"] += 1
    queue.put(dict(outcomes))


HANG = 600  # [s]: far beyond the reads' time on a loaded machine (seconds); a hang fails


def test_changed_bytes_anywhere_are_detected(tmp_path, rng):
    """Checksums on every part of the file: a byte changed anywhere gives a RunFileError
    (or, where it hit padding, the same data), never other data, another exception or a
    hang (run in a child process with a deadline for that reason)."""
    good = write_run(tmp_path / "good.h5", _run(rng, n=50))
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_flip_bytes, args=(good, 20261213, 150, queue))
    child.start()
    try:  # the outcome comes when the child is done; the limit only catches a hang
        outcomes = queue.get(timeout=HANG)
    except queue_module.Empty:
        pytest.fail(f"reading a corrupt file hung (no outcome within {HANG} s)")
    finally:
        child.kill()
        child.join()
    assert set(outcomes) <= {"RunFileError", "read, same data"}, outcomes
    assert outcomes["RunFileError"] >= 140


@pytest.mark.parametrize(
    "old, new",
    [
        (b"--V0 0.01", b"--V0 0.02"),  # inside a text attribute
        (np.float64(1.25).tobytes(), np.float64(1.5).tobytes()),  # the final state's Delta
        (b"sqrt(g d_p)", b"sqrt(g d_q)"),  # a unit
    ],
)
def test_a_changed_value_is_not_read_as_data(tmp_path, rng, old, new):
    """Text and small datasets sit under the object headers' checksums: a value changed
    in place gives a RunFileError instead of a run with the wrong value."""
    data = write_run(tmp_path / "good.h5", _run(rng)).read_bytes()
    assert old in data
    (tmp_path / "bad.h5").write_bytes(data.replace(old, new, 1))
    with pytest.raises(RunFileError, match="checksum"):
        load_run(tmp_path / "bad.h5")
