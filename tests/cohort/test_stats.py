"""`cohort_statistics` on cohort tables: subjects, groups, every test on the same subjects."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from vag.cohort import (
    GROUP_COLUMNS,
    ChiSquareTest,
    LogisticFit,
    TrendTest,
    cochran_armitage_test,
    cohort_statistics,
    subject_table,
)
from vag.errors import ParameterError

BINS = (20, 30, 40, 50, 60, 70, 90)


def _table(ages, crepitus, ids=None):
    ids = ids or [f"S{i:03d}" for i in range(len(ages))]
    return pd.DataFrame({"subject_id": ids, "age_years": ages, "crepitus": crepitus})


def test_groups_counts_and_wilson():
    ages = [21, 25, 29, 33, 38, 45, 47, 55, 66, 72, 80, 89]
    crep = [True, True, False, True, True, True, False, False, True, False, False, False]
    s = cohort_statistics(_table(ages, crep), age_bins=BINS)
    g = s.groups
    assert list(g.columns) == list(GROUP_COLUMNS)
    assert g["group"].tolist() == ["20-29", "30-39", "40-49", "50-59", "60-69", "70-90"]
    assert g["n_subjects"].tolist() == [3, 2, 2, 1, 1, 3]
    assert g["n_crepitus"].tolist() == [2, 2, 1, 0, 1, 0]
    assert g["prevalence"].tolist() == pytest.approx([2 / 3, 1, 0.5, 0, 1, 0])
    assert g.loc[0, "wilson_low"] == pytest.approx(0.2077, abs=1e-4)  # Wilson(2, 3)
    assert g.loc[0, "wilson_high"] == pytest.approx(0.9385, abs=1e-4)
    assert (s.n_subjects, s.n_grouped, s.n_sessions) == (12, 12, 12)
    assert isinstance(s.chi_square, ChiSquareTest) and s.chi_square.dof == 5
    assert isinstance(s.trend, TrendTest) and s.trend.z < 0
    assert s.trend.scores == (25.0, 35.0, 45.0, 55.0, 65.0, 80.0)
    assert isinstance(s.logistic, LogisticFit) and s.logistic.n_subjects == 12
    assert s.exact.method == "freeman-halton"
    assert any("expected count" in w for w in s.warnings)


def test_two_knees_count_once_with_crepitus_if_either_has_it():
    table = pd.DataFrame({"subject_id": ["A", "A", "B", "B", "C"],
                          "age_years": [30.0, 30.0, 50.0, 50.0, 70.0],
                          "knee": ["left", "right", "left", "right", "left"],
                          "crepitus": [False, True, False, False, True]})
    subjects = subject_table(table)
    assert subjects["subject_id"].tolist() == ["A", "B", "C"]
    assert subjects["crepitus"].tolist() == [True, False, True]
    assert subjects["n_sessions"].tolist() == [2, 2, 1]
    s = cohort_statistics(table, age_bins=BINS)
    assert (s.n_sessions, s.n_subjects) == (5, 3)
    assert s.groups["n_subjects"].sum() == 3


def test_unknown_and_outside_ages_are_left_out_and_counted():
    table = _table([25, np.nan, 15, 95, 45, 65], [True, True, False, True, False, False])
    s = cohort_statistics(table, age_bins=BINS)
    assert (s.n_unknown_age, s.n_outside_bins, s.n_grouped) == (1, 2, 3)
    assert "1 subject(s) of unknown age left out" in s.warnings
    assert "2 subject(s) outside the age bins 20-90 years left out" in s.warnings
    assert s.subjects.set_index("subject_id")["group"].to_dict() == {
        "S000": "20-29", "S001": "", "S002": "", "S003": "", "S004": "40-49", "S005": "60-69"}


def test_trend_uses_the_grouped_counts():
    rng = np.random.default_rng(5)
    ages = rng.uniform(20, 90, 90)
    crep = rng.random(90) < np.interp(ages, [20, 90], [0.85, 0.15])
    s = cohort_statistics(_table(ages, crep), age_bins=BINS, trend_scores="index")
    ref = cochran_armitage_test(s.groups["n_crepitus"], s.groups["n_subjects"])
    assert s.trend.z == pytest.approx(ref.z) and s.trend.p_decreasing < 0.01
    assert s.logistic.slope_per_year < 0 and s.logistic.odds_ratio_per_decade < 1


def test_crepitus_read_back_from_csv_text(tmp_path):
    table = _table([25, 35, 45, 55], ["True", "false", "1", "0"])
    assert subject_table(table)["crepitus"].tolist() == [True, False, True, False]
    path = tmp_path / "c.csv"
    _table([25, 35, 45], [True, None, False]).to_csv(path, index=False)
    s = cohort_statistics(pd.read_csv(path), age_bins=BINS)
    assert s.n_unknown_crepitus == 1 and s.n_grouped == 2
    with pytest.raises(ParameterError, match="crepitus value 'maybe' is not true/false"):
        subject_table(_table([25], ["maybe"]))


def test_missing_columns_and_bad_options():
    with pytest.raises(ParameterError, match=r"cohort table lacks column\(s\) crepitus \(has: "
                                             r"subject_id, age_years\)"):
        cohort_statistics(pd.DataFrame({"subject_id": ["a"], "age_years": [3.0]}),
                          age_bins=BINS)
    with pytest.raises(ParameterError, match="invalid trend_scores 'log'"):
        cohort_statistics(_table([25], [True]), age_bins=BINS, trend_scores="log")
    with pytest.raises(ParameterError, match="age_bins must increase strictly"):
        cohort_statistics(_table([25], [True]), age_bins=[30, 20])


@pytest.mark.parametrize(("ages", "crep"), [
    ([], []),  # empty
    ([40.0] * 6, [False] * 6),  # silent: nobody has crepitus, one age
    ([40.0] * 6, [True] * 6),  # constant
])
def test_degenerate_cohorts_give_reasons_not_errors(ages, crep):
    s = cohort_statistics(_table(ages, crep), age_bins=BINS)
    assert s.groups["n_subjects"].sum() == len(ages)
    for test in (s.chi_square, s.exact, s.trend, s.logistic):
        assert isinstance(test, str) and test
    doc = s.to_dict()
    json.dumps(doc, allow_nan=False)
    assert doc["chi_square"]["computed"] is False and doc["chi_square"]["reason"]
    assert doc["groups"][0]["prevalence"] in (None, 0.0, 1.0)


def test_to_dict_is_strict_json():
    s = cohort_statistics(_table([21, 25, 45, 47, 72, 80], [True, True, True, False, False,
                                                             False]), age_bins=BINS)
    doc = json.loads(json.dumps(s.to_dict(), allow_nan=False))
    assert doc["age_bins"] == list(map(float, BINS))
    assert doc["groups"][1]["prevalence"] is None  # empty 30-39 group
    assert doc["logistic"]["method"] == "firth" and doc["logistic"]["computed"] is True
    assert doc["trend"]["computed"] is True and doc["trend"]["z"] < 0


def test_sessions_without_goniometer_are_flagged_as_another_crepitus_definition():
    table = _table([25, 35, 45, 55], [True, False, True, False])
    table["has_goniometer"] = [True, "false", True, None]
    notes = cohort_statistics(table, age_bins=BINS).warnings
    assert [n for n in notes if "without goniometer" in n] == [
        "1 session(s) without goniometer: their crepitus is from the bursts of the whole "
        "recording, not from upward motions, so the cohort mixes two definitions"]
    table["has_goniometer"] = True
    assert not [n for n in cohort_statistics(table, age_bins=BINS).warnings
                if "goniometer" in n]
