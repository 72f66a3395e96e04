"""A scene that asks the MD for a stick-slip statistic is answered by a calibrated continuum
only where the cross-check's joint test passed near it (campaigns/scenes.py); else the MD
runs, and the reason says why the continuum was not taken."""

import math

import pytest

from stickslip.campaigns import scenes
from stickslip.campaigns.scenes import Scene, choose, stand_in_for_md


def _record(p_value: float, gate_failed: bool = False, model_mean: float = 80.0) -> dict:
    label = "calibrated" + (", gate failed" if gate_failed else "")
    column = f"pde ({label})"
    return {
        "rows": [
            {
                "V0": 0.01,
                "kappa": 2.7,
                "observable": "period",
                "md": {"mean": 79.0, "sem": 2.0, "n": 25},
                column: {"mean": model_mean, "sem": 1.0, "n": 30, "z": 0.4},
            }
        ],
        "joint": [{"V0": 0.01, "kappa": 2.7, "column": column, "p": p_value, "dof": 6}],
        "calibrations": {label: {"constants": {"eps": 0.001, "D": 0.1}}},
    }


SCENE = Scene(question="period", tolerance=0.1, parameters={"V0": 0.012, "kappa": 2.7}, model="md")


def test_a_column_that_passed_its_joint_test_stands_in_with_the_measured_difference():
    choice, why_not = stand_in_for_md(SCENE, _record(0.4))
    assert why_not == "" and choice.model == "pde"
    assert choice.constants == {"eps": 0.001, "D": 0.1}
    assert choice.bound == pytest.approx((1.0 + 2.0 + 1.0) / 79.0)  # |diff| + both errors
    assert "p = 0.4" in choice.reason and "stands in for the MD" in choice.reason


@pytest.mark.parametrize(
    "record, because",
    [
        (_record(0.01), "p = 0.01"),
        (_record(0.4, gate_failed=True), "gate not failed"),
        (_record(0.4, model_mean=95.0), "bound 0.24"),
    ],
)
def test_a_failed_test_a_failed_gate_or_a_wide_bound_leaves_the_md(record, because):
    choice, why_not = stand_in_for_md(SCENE, record)
    assert choice is None and because in why_not


def test_far_from_every_cross_check_scene_the_md_runs(monkeypatch):
    far = Scene(question="period", tolerance=0.1, parameters={"V0": 0.1, "kappa": 20.0}, model="md")
    choice, why_not = stand_in_for_md(far, _record(0.9))
    assert choice is None and "no cross-check scene within a factor 2" in why_not
    # the choice then is the MD's, and its reason carries why the continuum was not taken
    monkeypatch.setattr(scenes, "stand_in_for_md", lambda scene: (None, why_not))
    md = choose(far, [])
    assert md.model == "md" and why_not in md.reason and math.isnan(md.cost)
