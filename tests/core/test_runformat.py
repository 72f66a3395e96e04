"""The common HDF5 run format: round trip, provenance, atomic writes, bad files."""

import h5py
import numpy as np
import pytest

from stickslip.analysis import RunFileError, load_run
from stickslip.core import mobilisation, runformat
from stickslip.core.runformat import SCHEMA_VERSION, Profiles, Run, Series, write_run
from stickslip.core.validation import ParameterError


def _run():
    t = np.linspace(0, 1, 5)
    series = Series(t=t, x=t, V=t, sigma=-t, F=t, Delta=t, extra={"phase": np.zeros(5, np.int8)})
    profiles = Profiles(y=-np.arange(3.0), t=t[:2], rho=np.ones((2, 3)), v=np.zeros((2, 3)))
    return Run(
        model="pde",
        parameters={"m": 20.0, "noise": None},
        series=series,
        profiles=profiles,
        seed=7,
        wall_time_s=1.5,
        attrs={"n_steps": 4},
    )


def test_round_trip_with_provenance(tmp_path):
    path = write_run(tmp_path / "run.h5", _run())
    back = load_run(path)
    np.testing.assert_array_equal(back.series.sigma, -np.linspace(0, 1, 5))
    np.testing.assert_array_equal(back.profiles.rho, np.ones((2, 3)))
    assert back.parameters == {"m": 20.0, "noise": None}
    assert back.seed == 7 and back.model == "pde" and back.complete
    assert back.attrs["n_steps"] == 4
    assert back.package_version and back.created
    with h5py.File(path) as h5:
        assert h5["series/V"].attrs["units"].decode() == "sqrt(g d_p)"  # fixed-length UTF-8
        assert h5["parameters"].attrs["m"] == 20.0


def test_failed_write_leaves_no_file(tmp_path, monkeypatch):
    def broken(group, name, *args):
        raise OSError("disk full")

    monkeypatch.setattr(runformat, "_write_dataset", broken)
    with pytest.raises(OSError, match="disk full"):
        write_run(tmp_path / "run.h5", _run())
    assert list(tmp_path.iterdir()) == []


def test_bad_files_give_clear_errors(tmp_path):
    with pytest.raises(RunFileError, match="no such file"):
        load_run(tmp_path / "missing.h5")
    (tmp_path / "junk.h5").write_bytes(b"not hdf5 at all")
    with pytest.raises(RunFileError, match="cannot be read"):
        load_run(tmp_path / "junk.h5")
    good = write_run(tmp_path / "good.h5", _run())
    (tmp_path / "cut.h5").write_bytes(good.read_bytes()[:2000])
    with pytest.raises(RunFileError):
        load_run(tmp_path / "cut.h5")
    with h5py.File(tmp_path / "other.h5", "w") as h5:
        h5.attrs["format"] = "something-else"
    with pytest.raises(RunFileError, match="not a stickslip run file"):
        load_run(tmp_path / "other.h5")
    with h5py.File(good, "a") as h5:
        del h5["series/V"]
    with pytest.raises(RunFileError, match="series/V"):
        load_run(good)


def test_xarray_reads_the_axes_with_their_labels(tmp_path):
    xr = pytest.importorskip("xarray")
    run = _run()
    path = write_run(tmp_path / "run.h5", run)
    profiles = xr.open_dataset(path, group="profiles", engine="h5netcdf")
    assert profiles["rho"].dims == ("t", "y")
    np.testing.assert_array_equal(profiles["y"], run.profiles.y)
    np.testing.assert_array_equal(profiles["t"], run.profiles.t)
    series = xr.open_dataset(path, group="series", engine="h5netcdf")
    assert series["V"].dims == ("t",) and series["phase"].dims == ("t",)
    np.testing.assert_array_equal(series["t"], run.series.t)
    top = xr.open_dataset(path, engine="h5netcdf")
    assert top.attrs["model"] == "pde" and top.attrs["schema_version"] == SCHEMA_VERSION
    assert isinstance(top.attrs["parameters_json"], str)  # UTF-8 strings, not bytes


def test_schema_version_1_files_are_still_read(tmp_path):
    """Version 1 is version 2 without the dimension scales (the MD runs in data/md)."""
    path = write_run(tmp_path / "run.h5", _run())
    old = tmp_path / "v1.h5"
    with h5py.File(path) as new, h5py.File(old, "w") as h5:
        for key, value in new.attrs.items():
            h5.attrs[key] = value
        h5.attrs["schema_version"] = 1
        for group in ("parameters", "series", "profiles"):
            out = h5.create_group(group)
            for key, value in new[group].attrs.items():
                out.attrs[key] = value
            for name, dataset in new[group].items():
                out[name] = dataset[()]
    back = load_run(old)
    np.testing.assert_array_equal(back.series.sigma, _run().series.sigma)
    np.testing.assert_array_equal(back.profiles.rho, _run().profiles.rho)
    with h5py.File(old, "a") as h5:
        h5.attrs["schema_version"] = SCHEMA_VERSION + 1
    with pytest.raises(RunFileError, match=f"schema version {SCHEMA_VERSION + 1}, this stickslip"):
        load_run(old)


def test_mobilisation_counts_round_trip_and_give_rho_at_any_tolerance(tmp_path):
    """Per bin: 6 contacts at the Coulomb limit, 2 just below it (m = 0.995), 2 well below."""
    n_classes = mobilisation.EDGES.size - 1
    counts = np.zeros((2, 3, n_classes), dtype=np.float32)
    counts[..., -1] = 6
    counts[..., int(np.searchsorted(mobilisation.EDGES, 0.995, side="right")) - 1] = 2
    counts[..., 0] = 2
    run = _run()
    run.profiles.mobilisation = counts
    back = load_run(write_run(tmp_path / "run.h5", run))
    np.testing.assert_array_equal(back.profiles.mobilisation, counts)
    np.testing.assert_allclose(back.profiles.rho_at(1e-9), 0.4)
    np.testing.assert_allclose(back.profiles.rho_at(1e-2), 0.2)  # m = 0.995 slides at 1e-2
    np.testing.assert_allclose(back.profiles.rho_at(2e-3), 0.4)
    with pytest.raises(ParameterError, match="sliding tolerance = 2 is outside"):
        back.profiles.rho_at(2.0)
    plain = load_run(write_run(tmp_path / "plain.h5", _run())).profiles
    assert plain.mobilisation is None and plain.rho_at(1e-9) is plain.rho
    with pytest.raises(ParameterError, match="hold rho at 1e-09 only"):
        plain.rho_at(1e-2)


def test_the_surface_group_round_trips_with_labelled_axes(tmp_path):
    xr = pytest.importorskip("xarray")
    t, x = np.linspace(0, 1, 4), np.array([1.0, 3.0, 5.0])
    surface = runformat.Surface(
        x=x,
        t=t,
        vx=np.arange(12, dtype=np.float32).reshape(4, 3),
        plate_grains=np.array([3, 4, 4, 2], np.int32),
        plate_stuck=np.array([3, 2, 0, 2], np.int32),
        force=np.zeros(4),
        participation=np.array([2.5, 3.1, 1.0, 2.0], np.float32),
        depth=2.0,
    )
    path = write_run(tmp_path / "run.h5", Run(**{**_run().__dict__, "surface": surface}))
    back = load_run(path).surface
    assert back.depth == 2.0 and back.plate_stuck.tolist() == [3, 2, 0, 2]
    np.testing.assert_array_equal(back.vx, surface.vx)
    group = xr.open_dataset(path, group="surface", engine="h5netcdf")
    assert group["vx"].dims == ("t", "x") and group["plate_grains"].dims == ("t",)
    assert load_run(write_run(tmp_path / "bare.h5", _run())).surface is None
