"""`vag cohort DIR` on batch output folders (cohort.csv, or summary.json files only)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from vag.cli.main import app
from vag.cohort import cohort_statistics

runner = CliRunner()
AGES = [21, 24, 28, 33, 36, 44, 48, 52, 57, 63, 68, 71, 77, 84]
CREP = [1, 1, 1, 1, 0, 1, 0, 0, 1, 0, 0, 0, 0, 0]


def _cohort_dir(tmp_path, *, with_csv=True):
    out = tmp_path / "results"
    rows = []
    for i, (age, crep) in enumerate(zip(AGES, CREP, strict=True)):
        summary = {"subject_id": f"S{i:02d}", "age_years": float(age), "sex": "F",
                   "knee": "left", "group": None, "crepitus": bool(crep),
                   "n_upward_motions": 6, "n_upward_with_crepitus": 3 * crep,
                   "estimated_bifurcation_deg_s": None, "input": f"/data/S{i:02d}.h5",
                   "config": {"x": 1}, "warnings": [], "config_sha256": "c" * 64,
                   "input_sha256": "i" * 64, "vag_version": "0.1.0"}
        folder = out / f"S{i:02d}"
        folder.mkdir(parents=True)
        (folder / "summary.json").write_text(json.dumps(summary))
        rows.append({**summary, "session_file": f"S{i:02d}.h5", "output_dir": f"S{i:02d}"})
    if with_csv:
        pd.DataFrame(rows).drop(columns=["config", "input", "warnings"]).to_csv(
            out / "cohort.csv", index=False)
    return out


def test_cohort_writes_stats_and_groups(tmp_path):
    out = _cohort_dir(tmp_path)
    res = runner.invoke(app, ["cohort", str(out), "--no-report"])
    assert res.exit_code == 0, res.output
    assert "Crepitus by age group" in res.stdout and "20-29" in res.stdout
    assert "Cochran-Armitage trend: z = " in res.stdout
    doc = json.loads((out / "cohort_stats.json").read_text())
    expected = cohort_statistics(pd.DataFrame({"subject_id": [f"S{i:02d}" for i in range(14)],
                                               "age_years": AGES, "crepitus": CREP}),
                                 age_bins=(20, 30, 40, 50, 60, 70, 90))
    assert doc["trend"]["z"] == pytest.approx(expected.trend.z)
    assert doc["logistic"]["slope_per_year"] == pytest.approx(
        expected.logistic.slope_per_year)
    assert doc["table"] == "cohort.csv" and doc["vag_version"]
    groups = pd.read_csv(out / "age_groups.csv")
    assert groups["n_subjects"].tolist() == [3, 2, 2, 2, 2, 3]
    assert groups["n_crepitus"].tolist() == [3, 1, 1, 1, 0, 0]
    assert not (out / "cohort_report.html").exists()


def test_cohort_json_and_bins(tmp_path):
    out = _cohort_dir(tmp_path)
    res = runner.invoke(app, ["cohort", str(out), "--bins", "20,50,90", "--json",
                              "--no-report"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["age_bins"] == [20.0, 50.0, 90.0]
    assert [g["group"] for g in doc["groups"]] == ["20-49", "50-90"]
    assert [g["n_subjects"] for g in doc["groups"]] == [7, 7]
    assert doc["exact"]["method"] == "fisher"
    assert doc == json.loads((out / "cohort_stats.json").read_text())


@pytest.mark.parametrize(("yes", "no"), [("1", "0"), ("yes", "no"), ("TRUE", "False"),
                                         ("y", "n")])
def test_a_hand_made_cohort_csv_may_code_crepitus_as_words_or_digits(tmp_path, yes, no):
    out = tmp_path / "hand"
    out.mkdir()
    lines = ["subject_id,age_years,crepitus"] + [
        f"S{i:02d},{age},{yes if crep else no}" for i, (age, crep) in
        enumerate(zip(AGES, CREP, strict=True))] + ["S99,40,"]  # one without a result
    (out / "cohort.csv").write_text("\n".join(lines) + "\n")
    res = runner.invoke(app, ["cohort", str(out), "--json", "--no-report"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert (doc["n_subjects"], doc["n_grouped"], doc["n_unknown_crepitus"]) == (15, 14, 1)
    assert sum(g["n_crepitus"] for g in doc["groups"]) == sum(CREP)


def test_a_cohort_csv_with_an_unreadable_crepitus_value_is_one_error(tmp_path):
    out = tmp_path / "hand"
    out.mkdir()
    (out / "cohort.csv").write_text("subject_id,age_years,crepitus\nA,25,1\nB,35,maybe\n")
    res = runner.invoke(app, ["cohort", str(out), "--no-report"])
    assert res.exit_code == 1
    assert res.stderr.strip() == (f"vag: error: {out / 'cohort.csv'}: crepitus value 'maybe' "
                                  "is not true/false")
    assert not (out / "cohort_stats.json").exists()


def test_cohort_rebuilds_the_table_from_summaries(tmp_path):
    out = _cohort_dir(tmp_path, with_csv=False)
    res = runner.invoke(app, ["cohort", str(out), "--no-report", "--json"])
    assert res.exit_code == 0, res.output
    assert "rebuilt it from 14 summary.json files" in res.stderr
    table = pd.read_csv(out / "cohort.csv")
    assert table["subject_id"].tolist() == [f"S{i:02d}" for i in range(14)]
    assert table["session_file"].tolist() == [f"/data/S{i:02d}.h5" for i in range(14)]
    assert json.loads(res.stdout)["n_subjects"] == 14


def test_cohort_report_is_written(tmp_path):
    out = _cohort_dir(tmp_path)
    res = runner.invoke(app, ["cohort", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "cohort_report.html").stat().st_size > 1000
    assert list((out / "figures").glob("*.png"))
    assert "cohort_report.html" in res.stdout


def test_cohort_out_elsewhere_and_set(tmp_path):
    out = _cohort_dir(tmp_path)
    other = tmp_path / "stats"
    res = runner.invoke(app, ["cohort", str(out), "--out", str(other), "--no-report",
                              "--set", "cohort.confidence_level=0.9"])
    assert res.exit_code == 0, res.output
    doc = json.loads((other / "cohort_stats.json").read_text())
    assert doc["confidence_level"] == 0.9
    assert not (out / "cohort_stats.json").exists()


def test_cohort_out_that_cannot_be_written_is_one_error(tmp_path):
    out = _cohort_dir(tmp_path)
    bad = out / "cohort.csv" / "sub"  # below a file
    res = runner.invoke(app, ["cohort", str(out), "--out", str(bad)])
    assert res.exit_code == 1, res.output
    assert res.stderr.strip() == \
        f"vag: error: {bad}: cannot write the cohort outputs: Not a directory"


@pytest.mark.parametrize(("args", "code", "message"), [
    (["--bins", "20,x"], 2, "'20,x' is not a comma-separated list of ages"),
    (["--bins", "50,30"], 1, "vag: error: --bins: [cohort]: age_bins must be two or more "
     "increasing edges"),
    (["--set", "cohort.trend_scores=log"], 1, "cohort.trend_scores"),
])
def test_cohort_option_errors(tmp_path, args, code, message):
    out = _cohort_dir(tmp_path)
    res = runner.invoke(app, ["cohort", str(out), "--no-report", *args])
    assert res.exit_code == code
    assert message in " ".join(res.stderr.split())


def test_cohort_folder_errors(tmp_path):
    res = runner.invoke(app, ["cohort", str(tmp_path / "nope")])
    assert res.exit_code == 1
    assert "nope: no such folder (give the output folder of vag batch)" in res.stderr
    (tmp_path / "empty").mkdir()
    res = runner.invoke(app, ["cohort", str(tmp_path / "empty")])
    assert res.exit_code == 1
    assert "no cohort.csv and no summary.json found; run `vag batch` first" in res.stderr
    assert res.stderr.count("\n") == 1


def test_cohort_with_nobody_crepitus_says_why_tests_are_missing(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    pd.DataFrame({"subject_id": ["a", "b", "c"], "age_years": [25.0, 45.0, np.nan],
                  "crepitus": [False, False, True]}).to_csv(out / "cohort.csv", index=False)
    res = runner.invoke(app, ["cohort", str(out), "--no-report"])
    assert res.exit_code == 0, res.output
    assert "chi-square: not computed (no subject has crepitus)" in res.stdout
    assert "1 subject(s) of unknown age left out" in res.stderr


@pytest.mark.parametrize(("text", "message"), [
    ("subject_id,age_years,crepitus\nA,25,1\nB,3", "line 3: 2 fields, expected 3 (a cut or "
     "hand-edited table?)"),
    ("subject_id,age_years,crepitus\nA,25,1\nB,forty,0\n", "line 3: age_years value 'forty' "
     "is not a number"),
    ("", "empty cohort table (no header line)"),
    # The file's line, past blank lines and a quoted field over two lines.
    ("subject_id,age_years,crepitus\nA,25,1\n\n\nB,abc,0\n",
     "line 5: age_years value 'abc' is not a number"),
    ('subject_id,age_years,group,crepitus\nA,25,"young\ngroup",1\nB,x,old,0\n',
     "line 4: age_years value 'x' is not a number"),
    ("subject_id,age_years,crepitus\nA,25," + "x" * 200_000 + "\n",
     "line 2: field larger than field limit (131072)"),
])
def test_a_cut_or_garbled_cohort_csv_is_one_error(tmp_path, text, message):
    out = tmp_path / "hand"
    out.mkdir()
    (out / "cohort.csv").write_text(text)
    res = runner.invoke(app, ["cohort", str(out), "--no-report"])
    assert res.exit_code == 1
    assert res.stderr.strip() == f"vag: error: {out / 'cohort.csv'}: {message}"
