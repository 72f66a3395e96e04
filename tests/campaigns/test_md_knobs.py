"""The knob rule of the MD trade table: the cheapest setting the table cannot tell from the
finest (within one combined standard error) in every statistic asked for."""

import pytest

from stickslip.campaigns.md_answers import cheapest_indistinguishable, choose_knobs


def row(knob, knob_value, observable, value, sem, cost):
    return {
        "knob": knob,
        "knob_value": knob_value,
        "observable": observable,
        "value": value,
        "sem": sem,
        "cost": cost,
    }


# dt_factor 50 (finest), 35 and 25; 25 is cheapest but its onset moved by 1.5 combined s.e.
ROWS = [
    row("dt_factor", 50.0, "period", 20.0, 2.0, 1.0),
    row("dt_factor", 35.0, "period", 21.0, 2.0, 0.7),
    row("dt_factor", 25.0, "period", 19.0, 2.0, 0.5),
    row("dt_factor", 50.0, "onset_stress_ratio", 0.36, 0.01, 1.0),
    row("dt_factor", 35.0, "onset_stress_ratio", 0.365, 0.01, 0.7),
    row("dt_factor", 25.0, "onset_stress_ratio", 0.36 + 1.5 * 2**0.5 * 0.01, 0.01, 0.5),
]


def test_one_statistic_beyond_one_error_rules_a_setting_out():
    found = cheapest_indistinguishable(ROWS, "dt_factor", ["period", "onset_stress_ratio"])
    assert found["value"] == 35.0 and found["finest"] == 50.0
    assert found["cost_ratio"] == pytest.approx(0.7)
    assert found["z"]["onset_stress_ratio"] == pytest.approx(0.5 / 2**0.5)
    # asked for the period alone, the cheapest setting is admissible
    assert cheapest_indistinguishable(ROWS, "dt_factor", ["period"])["value"] == 25.0


def test_a_knob_the_table_lacks_gives_nothing_and_the_question_its_knobs():
    assert cheapest_indistinguishable(ROWS, "kn", ["period"]) == {}
    knobs, why = choose_knobs(ROWS, "onset_stress_ratio")
    assert knobs == {"dt_factor": 35.0} and "0.70x its cost" in why


def test_rows_without_an_error_bar_are_admitted_only_when_equal():
    rows = [
        row("kn", 2e5, "period", 20.0, 0.0, 1.0),
        row("kn", 5e4, "period", 20.0, 0.0, 0.5),
        row("kn", 1e4, "period", 18.0, 0.0, 0.3),
    ]
    assert cheapest_indistinguishable(rows, "kn", ["period"])["value"] == 5e4
