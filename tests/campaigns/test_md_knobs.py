"""The knob rule of the MD trade table (analysis/equivalence.py, campaigns/md_answers.py): a
cheaper setting is admitted when the 90 % interval of its relative difference from the finest
lies inside the tolerance, refused when it lies beyond it, and otherwise left undecided with
the slips it would take."""

import math

import numpy as np
import pytest

from stickslip.analysis.equivalence import (
    ADMITTED,
    REFUSED,
    UNDECIDED,
    confidence_after_looks,
    equivalence,
    paired_equivalence,
    slips_to_decide,
)
from stickslip.campaigns.md_answers import cheapest_equivalent, choose_knobs
from stickslip.core.validation import ParameterError


def row(knob, knob_value, observable, value, sem, cost):
    return {
        "knob": knob,
        "knob_value": knob_value,
        "observable": observable,
        "value": value,
        "sem": sem,
        "cost": cost,
    }


TOL = {"period": 0.1, "onset_stress_ratio": 0.05}


def test_a_setting_equal_to_the_reference_with_enough_slips_is_admitted():
    # period 80 +- 1 (about 100 slips of spread 10): the interval +-2.9 % sits inside 10 %
    found = equivalence(80.5, 1.0, 80.0, 1.0, 0.1)
    assert found.verdict == ADMITTED and found.low > -0.1 and found.high < 0.1


def test_a_setting_two_tolerances_off_is_refused():
    found = equivalence(96.0, 1.0, 80.0, 1.0, 0.1)  # +20 %, two tolerances
    assert found.verdict == REFUSED and found.low >= 0.1
    assert equivalence(64.0, 1.0, 80.0, 1.0, 0.1).verdict == REFUSED  # and below


def test_too_few_slips_are_undecided_with_the_slips_it_would_take():
    # +2 % measured, but 13 slips of spread 0.5 leave errors of 14 %: undecided either way
    sem = 0.5 * 80 / math.sqrt(13)
    found = equivalence(81.6, sem, 80.0, sem, 0.1)
    assert found.verdict == UNDECIDED and found.more_slips > 1
    # with that many more slips (errors shrunk by its square root) it is decided: admitted
    shrunk = sem / math.sqrt(found.more_slips * 1.01)
    assert equivalence(81.6, shrunk, 80.0, shrunk, 0.1).verdict == ADMITTED
    assert "not enough slips to tell" in found.text() and "x the slips" in found.text()


def test_the_rule_admits_a_setting_that_changes_nothing_as_often_as_its_confidence_allows(rng):
    """Unlike one combined standard error, the rule's false refusals do not come by chance:
    with errors 0.15 of the tolerance, a setting equal to the finest is admitted nearly always
    (its interval is +-0.35 tolerances wide about a difference of spread 0.21), never
    refused."""
    truth, sem = 1.0, 0.015
    verdicts = [
        equivalence(rng.normal(truth, sem), sem, rng.normal(truth, sem), sem, 0.1).verdict
        for _ in range(500)
    ]
    assert verdicts.count(REFUSED) == 0 and verdicts.count(ADMITTED) >= 0.98 * 500


def _pairs(rng, n, shift, correlation, spread=0.3, mean=80.0):
    """n pairs of slips of relative spread ``spread`` and the given correlation, the setting's
    shifted by ``shift`` (relative) from the finest's."""
    common = rng.normal(size=n)
    own = rng.normal(size=(2, n))
    a, b = np.sqrt(correlation), np.sqrt(1.0 - correlation)
    finest = mean * (1.0 + spread * (a * common + b * own[0]))
    setting = mean * (1.0 + shift) * (1.0 + spread * (a * common + b * own[1]))
    return setting, finest


def test_paired_slips_alike_decide_where_as_many_independent_ones_cannot(rng):
    """30 pairs of spread 0.3 correlated at 0.95: the paired interval is about sqrt(2 x 0.05)
    = 0.32 of the independent one, inside +-10 %; the same slips taken as independent leave
    the setting undecided."""
    setting, finest = _pairs(rng, 30, 0.0, 0.95)
    paired = paired_equivalence(setting, finest, 0.1)
    sem = lambda x: x.std(ddof=1) / math.sqrt(len(x))  # noqa: E731
    unpaired = equivalence(setting.mean(), sem(setting), finest.mean(), sem(finest), 0.1)
    assert paired.verdict == ADMITTED and unpaired.verdict == UNDECIDED
    assert (paired.high - paired.low) < 0.45 * (unpaired.high - unpaired.low)


def test_paired_slips_two_tolerances_off_are_refused_and_few_are_undecided(rng):
    setting, finest = _pairs(rng, 30, 0.2, 0.95)
    assert paired_equivalence(setting, finest, 0.1).verdict == REFUSED
    setting, finest = _pairs(rng, 5, 0.0, 0.3)
    found = paired_equivalence(setting, finest, 0.1)
    assert found.verdict == UNDECIDED and found.more_slips > 1


def test_paired_rule_never_refuses_a_setting_that_changes_nothing(rng):
    """At 40 pairs correlated at 0.9 (errors about 0.2 of the tolerance) an equal setting is
    admitted in nearly every study: Student's t keeps the interval honest at few pairs."""
    verdicts = [paired_equivalence(*_pairs(rng, 40, 0.0, 0.9), 0.1).verdict for _ in range(300)]
    assert verdicts.count(REFUSED) == 0 and verdicts.count(ADMITTED) >= 0.95 * 300


def test_looks_keep_a_study_that_ran_on_from_admitting_a_setting_at_the_margin(rng):
    """A study that reads its verdict at 20 pairs and, undecided, runs on to 40 and reads it
    again admits a setting 10 % off (on the tolerance) more often than 5 % at 90 % each look;
    at the looks' confidence (95 % each) at most 5 %, and one look's interval stays 90 %."""
    tolerance = 0.1

    def admitted(confidence):
        setting, finest = _pairs(rng, 40, tolerance, 0.9)
        first = paired_equivalence(setting[:20], finest[:20], tolerance, confidence)
        if first.verdict != UNDECIDED:
            return first.verdict == ADMITTED
        return paired_equivalence(setting, finest, tolerance, confidence).verdict == ADMITTED

    studies = 4000
    naive = sum(admitted(0.90) for _ in range(studies)) / studies
    charged = sum(admitted(confidence_after_looks(2)) for _ in range(studies)) / studies
    assert naive > 0.065 and charged < 0.05
    assert confidence_after_looks(1) == 0.90 and confidence_after_looks(3) == pytest.approx(
        1.0 - 0.1 / 3.0
    )
    with pytest.raises(ParameterError, match="looks = 0: valid >= 1"):
        confidence_after_looks(0)


def test_paired_rule_refuses_bad_input_naming_it():
    with pytest.raises(ParameterError, match="pairs = 2"):
        paired_equivalence([1.0, 2.0], [1.0, 2.0], 0.1)
    with pytest.raises(ParameterError, match="3 against 4 finest"):
        paired_equivalence([1.0, 2.0, 3.0], [1.0, 2.0, 3.0, 4.0], 0.1)


ROWS = [
    # dt_factor 50 (finest), 35, 25: 35 equal and admitted, 25 too noisy to tell
    row("dt_factor", 50.0, "period", 20.0, 0.3, 1.0),
    row("dt_factor", 35.0, "period", 20.2, 0.3, 0.7),
    row("dt_factor", 25.0, "period", 20.4, 1.5, 0.5),
    row("dt_factor", 50.0, "onset_stress_ratio", 0.36, 0.002, 1.0),
    row("dt_factor", 35.0, "onset_stress_ratio", 0.362, 0.002, 0.7),
    row("dt_factor", 25.0, "onset_stress_ratio", 0.36, 0.002, 0.5),
    # kn 2e5 (finest), 5e4 (refused: -30 % in the period)
    row("kn", 2e5, "period", 20.0, 0.3, 1.0),
    row("kn", 5e4, "period", 14.0, 0.3, 0.5),
]


def test_the_cheapest_admitted_setting_and_the_cheaper_undecided_ones():
    found = cheapest_equivalent(ROWS, "dt_factor", ["period", "onset_stress_ratio"], TOL)
    assert found["value"] == 35.0 and found["cost_ratio"] == pytest.approx(0.7)
    assert list(found["undecided"]) == [25.0]
    assert found["undecided"][25.0]["equivalence"]["period"].verdict == UNDECIDED
    assert cheapest_equivalent(ROWS, "kn", ["period"], TOL)["value"] == 2e5  # 5e4 refused
    assert cheapest_equivalent(ROWS, "grains", ["period"], TOL) == {}


def test_a_scenes_tolerance_picks_the_knobs_and_the_reason_names_the_undecided():
    knobs, why = choose_knobs(ROWS, "period", 0.1)
    assert knobs == {"dt_factor": 35.0, "kn": 2e5}
    assert "dt_factor = 25 not enough slips to tell" in why
    loose, _ = choose_knobs(ROWS, "period", 0.5)  # 25 decided at a loose tolerance
    assert loose["dt_factor"] == 25.0
    assert np.isfinite(cheapest_equivalent(ROWS, "dt_factor", ["period"], TOL)["cost_ratio"])


def test_the_layers_depth_is_chosen_by_the_same_rule_and_the_reason_names_its_row():
    depth = [
        row("depth", 30.0, "period", 20.0, 0.3, 1.0),  # the paper's depth, the finest
        row("depth", 20.0, "period", 20.1, 0.3, 0.68),  # admitted at 10 %
        row("depth", 15.0, "period", 26.0, 0.3, 0.5),  # refused: +30 %
    ]
    knobs, why = choose_knobs(ROWS + depth, "period", 0.1)
    assert knobs == {"dt_factor": 35.0, "kn": 2e5, "depth": 20.0}
    assert "the row depth 20 of the trade study, admitted" in why


def test_the_slips_to_decide_make_the_interval_as_wide_as_the_room_left_by_the_difference():
    n = slips_to_decide(0.2, 0.1)
    sem = 0.2 / math.sqrt(n)  # relative sem of each setting's mean over n slips
    found = equivalence(1.0, sem, 1.0, sem, 0.1)
    assert found.high == pytest.approx(0.1, rel=1e-9)  # the interval just reaches the tolerance
    assert slips_to_decide(0.2, 0.1, difference=0.05) == pytest.approx(4 * n)  # half the room
    assert math.isinf(slips_to_decide(0.2, 0.1, difference=0.1))


def _record(scene, value, reference, branch, cost_ratio=0.5, knob="dt_factor", **more):
    """A branched-pairs record (campaigns.branched.study_table's) of ``wait`` values."""
    return more | {
        "scene": {"name": scene, "spec": {"knob": knob, "value": value}},
        "members": {
            "seed1": {
                "reference": [{"wait": w} for w in reference],
                f"{knob}{value:g}": [{"wait": w} for w in branch],
            }
        },
        "cost_ratio": cost_ratio,
    }


def test_branched_pairs_admit_a_cheaper_step_only_where_every_point_admits_it(rng):
    """The table's own evidence stops at dt_factor 35 for the period; pairs of waits alike
    to 1 % at two points take 25, and one point 30 % off keeps 35, the reason naming both."""
    reference = rng.uniform(40.0, 120.0, 30)
    alike = reference * (1.0 + rng.normal(0.0, 0.01, 30))
    both = [_record("paper", 25.0, reference, alike), _record("cheap", 25.0, reference, alike)]
    knobs, why = choose_knobs(ROWS, "period", 0.1, both)
    assert knobs["dt_factor"] == 25.0
    assert why.startswith("dt_factor = 25: admitted by branched pairs (0.50x its cost)")
    assert "the paper scene's 30 pairs admitted" in why and "the cheap scene's 30 pairs" in why
    off = [both[0], _record("cheap", 25.0, reference, 1.3 * alike)]
    knobs, why = choose_knobs(ROWS, "period", 0.1, off)
    assert knobs["dt_factor"] == 35.0
    assert "dt_factor = 25 by branched pairs" in why and "the cheap scene's 30 pairs refused" in why


def test_pairs_of_the_setting_the_table_chose_add_nothing(rng):
    reference = rng.uniform(40.0, 120.0, 30)
    record = _record("cheap", 35.0, reference, reference * 1.002, cost_ratio=0.6)  # below 0.7
    knobs, why = choose_knobs(ROWS, "period", 0.1, [record])
    assert knobs["dt_factor"] == 35.0 and "branched pairs" not in why


def test_branched_pairs_of_the_contact_stiffness_never_choose_kn(rng):
    """kn pairs alike to 1 % do not take kn = 2e4 (a switch of stiffness leaves its trace on
    the next slips: PAIRS_CHOOSE), nor does the reason cite them; the step's pairs still do."""
    reference = rng.uniform(40.0, 120.0, 30)
    alike = reference * (1.0 + rng.normal(0.0, 0.01, 30))
    soft = _record("paper", 2e4, reference, alike, cost_ratio=0.3, knob="kn")
    knobs, why = choose_knobs(ROWS, "period", 0.1, [soft])
    assert knobs == {"dt_factor": 35.0, "kn": 2e5} and "branched pairs" not in why
    both = [
        soft,
        _record("paper", 25.0, reference, alike),
        _record("cheap", 25.0, reference, alike),
    ]
    knobs, why = choose_knobs(ROWS, "period", 0.1, both)
    assert knobs == {"dt_factor": 25.0, "kn": 2e5}
    assert "kn = 20000:" not in why and "kn = 20000 " not in why


def test_a_record_looked_at_twice_admits_at_the_confidence_of_its_looks(rng):
    """Waits 3 % apart with a paired error of 3.7 %, their interval inside +-10 % at 90 %
    (+9.4 %) but not at 95 % (+10.7 %): the record whose verdict was recorded at 15 pairs
    before (two looks) does not take dt_factor 25; the same pairs looked at once do, and a
    record without looks counts as one."""
    reference = rng.uniform(40.0, 120.0, 30)
    share = rng.normal(size=30)
    share = 0.205 * (share - share.mean()) / share.std(ddof=1)  # each pair's, exactly
    branch = 1.03 * reference + reference.mean() * share
    once = paired_equivalence(branch, reference, 0.1)
    twice = paired_equivalence(branch, reference, 0.1, confidence_after_looks(2))
    assert once.verdict == ADMITTED and twice.verdict == UNDECIDED and twice.confidence == 0.95
    knobs, why = choose_knobs(ROWS, "period", 0.1, [_record("paper", 25.0, reference, branch)])
    assert knobs["dt_factor"] == 25.0 and "90 % interval" in why
    looked = _record("paper", 25.0, reference, branch, looks=[15, 30])
    knobs, why = choose_knobs(ROWS, "period", 0.1, [looked])
    assert knobs["dt_factor"] == 35.0 and "the paper scene's 30 pairs not enough slips" in why
