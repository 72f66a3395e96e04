"""V0 sweeps on a Dask cluster: the process pool's table, a worker killed mid-point, resume."""

import csv
import os
import signal
import threading
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from stickslip.campaigns import sweep_dask  # noqa: E402
from stickslip.campaigns.sweep import SweepSpec, run_sweep  # noqa: E402
from stickslip.cli import main  # noqa: E402

SPEC = SweepSpec(model="reduced", V0=(0.01, 0.02, 0.05, 0.1), kappas=(2.7,), direction="both")
HOLD_V0 = 0.05  # the point whose first run is held until the test kills its worker


@pytest.fixture
def cluster():
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        worker_dashboard_address=None,
    ) as cluster:
        yield cluster


class RunCounter(distributed.WorkerPlugin):
    """Counts, in ``log``, every model run and every point file written by any worker
    (restarted ones too); the first run of the point at HOLD_V0 continued from a state
    (up or down chain, whichever comes first) marks ``log/held`` with its process id and
    waits to be killed."""

    def __init__(self, log: str):
        self.log = log

    def setup(self, worker):
        import uuid

        from stickslip.campaigns import sweep

        log = Path(self.log)
        real_run, real_write = sweep._run_model, sweep.write_run

        def run_model(spec, p, t_end, initial, path):
            (log / f"run-{p.V0:g}-{uuid.uuid4().hex}").touch()
            if p.V0 == HOLD_V0 and initial is not None:
                try:
                    fd = os.open(log / "held", os.O_CREAT | os.O_EXCL | os.O_WRONLY)
                except FileExistsError:
                    pass
                else:
                    os.write(fd, str(os.getpid()).encode())
                    os.close(fd)
                    while True:  # held until the test's SIGKILL ends the worker (no clock)
                        signal.pause()
            return real_run(spec, p, t_end, initial, path)

        def write_run(path, run):
            out = real_write(path, run)
            (log / f"write-{Path(path).stem}-{uuid.uuid4().hex}").touch()
            return out

        sweep._run_model, sweep.write_run = run_model, write_run


def _table(folder):
    """The sweep table's rows without the wall time (the one column that may differ)."""
    with open(folder / "sweep.csv", newline="") as fh:
        return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(fh)]


def test_cluster_gives_the_process_pools_table(tmp_path, cluster):
    run_sweep(SPEC, tmp_path / "pool", jobs=2, progress=False)
    run_sweep(SPEC, tmp_path / "dask", progress=False, scheduler=cluster.scheduler_address)
    pool, dask = _table(tmp_path / "pool"), _table(tmp_path / "dask")
    assert len(pool) == 8 and dask == pool
    names = {p.name for p in (tmp_path / "pool" / "points").iterdir()}
    assert {p.name for p in (tmp_path / "dask" / "points").iterdir()} == names
    assert names == {f"{row['key']}.h5" for row in pool}


def test_worker_killed_mid_point_runs_every_point_once(tmp_path, cluster):
    log = tmp_path / "log"
    log.mkdir()
    with distributed.Client(cluster) as client:
        client.register_plugin(RunCounter(str(log)), name="run-counter")
        finished = threading.Event()
        killer = _kill_when_held(log, finished)
        try:
            run_sweep(SPEC, tmp_path / "dask", progress=False, scheduler=cluster.scheduler_address)
        finally:
            finished.set()
        killed = killer()
        assert killed not in client.run(os.getpid).values()  # the nanny started a new one
    runs = sorted(p.name for p in log.glob("run-*"))
    writes = sorted(p.name.split("-")[1] for p in log.glob("write-*"))
    table = _table(tmp_path / "dask")
    # every point once in the table, each file written once; the held run died unfinished
    assert sorted((r["direction"], r["index"]) for r in table) == sorted(
        (d, str(i)) for d in ("down", "up") for i in range(4)
    )
    assert writes == sorted(r["key"] for r in table)
    assert len(runs) == 8 + 1 and sum(r.startswith(f"run-{HOLD_V0:g}-") for r in runs) == 3
    assert not [p for p in (tmp_path / "dask" / "points").iterdir() if p.name.startswith(".")]
    run_sweep(SPEC, tmp_path / "pool", jobs=2, progress=False)
    assert table == _table(tmp_path / "pool")


def _kill_when_held(log: Path, finished: threading.Event):
    """Start watching for the held point (until it is held, or the sweep has ``finished``
    without holding one); returns a function that waits for the kill and gives the killed
    process id."""
    killed = []

    def watch():
        while not (log / "held").exists() or not (log / "held").read_text():
            if finished.wait(0.02):  # the sweep ended: no point was held
                return
        pid = int((log / "held").read_text())
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    thread = threading.Thread(target=watch)
    thread.start()

    def wait() -> int:
        thread.join()
        assert killed, "no point was held: the worker was never killed"
        return killed[0]

    return wait


def test_local_cluster_from_the_command_line_resumes(tmp_path, capsys):
    args = ["sweep", "--V0", "0.01:0.1:2", "--direction", "up", "--out", str(tmp_path)]
    assert main([*args, "--scheduler", "local", "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert "[sweep] 2/2 kappa = 2.7 up" in err and "(reused)" not in err
    points = sorted((tmp_path / "points").glob("*.h5"))
    stamps = {p: p.stat().st_mtime_ns for p in points}
    first = _table(tmp_path)
    assert main([*args, "--scheduler", "local", "--workers", "1"]) == 0
    assert capsys.readouterr().err.count("(reused)") == 2
    assert {p: p.stat().st_mtime_ns for p in points} == stamps and _table(tmp_path) == first


def test_bad_scheduler_options_on_the_command_line(tmp_path, capsys, monkeypatch):
    out = tmp_path / "x"
    base = ["sweep", "--V0", "0.01:0.1:2", "--out", str(out)]
    assert main([*base, "--scheduler", "local", "--workers", "0"]) == 2
    assert "workers = 0 is outside the valid range [1, 4096]" in capsys.readouterr().err
    monkeypatch.setattr(sweep_dask, "CONNECT_TIMEOUT_S", 0.5)
    assert main([*base, "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "scheduler = 'tcp://127.0.0.1:1' cannot be reached" in err[0]
    assert not out.exists()
