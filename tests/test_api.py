"""The package's face (stickslip/__init__.py, campaigns/api.py): every name it lists resolves,
and a model run by name gives the same run as the registry's."""

import pytest

import stickslip
from stickslip.campaigns import registry
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.core.validation import ParameterError


def test_every_name_of_the_face_resolves():
    for name in stickslip.__all__:
        assert getattr(stickslip, name) is not None, name
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        stickslip.nothing  # noqa: B018


def test_a_model_run_by_name_is_the_registrys_run(tmp_path):
    run = stickslip.run("reduced", t_end=300, V0=0.03, rtol=1e-4, out=tmp_path / "r.h5")
    entry = registry.get("reduced")
    same = entry.run(
        ContinuumParameters(V0=0.03), Noise(rate=1e-4), entry.settings({"rtol": 1e-4}), t_end=300
    )
    assert run.series.Delta == pytest.approx(same.series.Delta)
    back = stickslip.read_run(tmp_path / "r.h5")
    assert stickslip.slip_statistics(back)["n_slips"] == stickslip.slip_statistics(run)["n_slips"]
    with pytest.raises(ParameterError, match="no such setting"):
        stickslip.run("reduced", t_end=1, grains=5)
