"""`vag simulate session|cohort` as a user runs them (typer's CliRunner)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from vag.cli.main import app
from vag.cli.simulate import PRESET_NAMES
from vag.io import read_session, validate_session
from vag.simulate import PRESETS, read_truth

runner = CliRunner()
FAST = ["--set", "simulate.angle_extended_deg=75", "--set", "simulate.pause_min_s=0.5",
        "--set", "simulate.pause_max_s=0.5", "--set", "simulate.lead_s=0.5",
        "--set", "simulate.goniometer_rate_hz=500", "--mic-rate", "8000"]


def test_preset_names_match_the_library():
    assert tuple(PRESETS) == PRESET_NAMES


@pytest.mark.parametrize(("preset", "crepitus"), [("young-crepitus", True),
                                                  ("old-none", False)])
def test_presets(tmp_path, preset, crepitus):
    out = tmp_path / f"{preset}.h5"
    result = runner.invoke(app, ["simulate", "session", "--out", str(out), "--preset", preset,
                                 "--motions", "1", "--velocity-deg-s", "5", *FAST])
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.output
    validate_session(out)
    with read_session(out) as s:
        truth = read_truth(s)
        assert s.subject.age_years == PRESETS[preset].age_years
        assert s.subject.group == preset
    assert truth["preset"] == preset
    assert bool(truth["crepitus"]) is crepitus
    # the preset's subject has the median parameters of its age: a fixed critical velocity
    expected = 13.6 if preset == "young-crepitus" else 1.5
    assert truth["critical_angular_velocity_deg_s"] == pytest.approx(expected, abs=0.1)


def test_session_options_and_json(tmp_path):
    out = tmp_path / "s.h5"
    args = ["simulate", "session", "--out", str(out), "--subject-id", "LYON-07", "--age", "64",
            "--sex", "M", "--knee", "left", "--seed", "9", "--motions", "2",
            "--velocity-deg-s", "4", "--velocity-deg-s", "12", "--snr-db", "15", "--gain",
            "3", "--clicks", "2", "--storage", "float32", "--no-goniometer", "--json", *FAST]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert summary["path"] == str(out) and summary["n_motions"] == 4
    assert summary["n_clicks"] == 2
    with read_session(out) as s:
        t = read_truth(s)
        assert (s.subject.subject_id, s.subject.sex, s.subject.knee) == ("LYON-07", "M", "left")
        assert s.subject.age_years == 64
        assert s.mic.rate == 8000 and s.mic.raw_dtype == np.float32
        assert s.goniometer is None
    assert t["seed"] == 9 and t["rig_gain"] == 3 and t["snr_db"] == 15
    assert t["motion_nominal_velocity_deg_s"].tolist() == [4, 4, 12, 12]
    assert t["click_times_s"].size == 2
    again = runner.invoke(app, args)
    assert again.output == result.output  # reproducible


@pytest.mark.parametrize(("args", "code", "message"), [
    (["--preset", "teen"], 2, "Invalid value for '--preset'"),
    (["--mic-rate", "1000"], 2, "Invalid value for '--mic-rate'"),
    (["--set", "simulate.bogus=1"], 1, "unknown key simulate.bogus"),
    (["--snr-db", "-100"], 1, "vag: error: --snr-db: key simulate.snr_db = -100.0: Input "
     "should be greater than or equal to -20"),
    (["--set", "simulate.snr_db=200"], 1, "simulate.snr_db = 200"),
    (["--set", "simulate.reference_velocity_mm_s=50"], 1,
     "the reference model does not stick-slip at 50 mm/s"),
])
def test_session_errors(tmp_path, args, code, message):
    out = tmp_path / "x.h5"
    result = runner.invoke(app, ["simulate", "session", "--out", str(out), *args])
    assert result.exit_code == code
    assert message in " ".join(result.output.split())
    assert not out.exists()


def test_cohort_command(tmp_path):
    out = tmp_path / "cohort"
    result = runner.invoke(app, ["simulate", "cohort", "--subjects", "2", "--out", str(out),
                                 "--seed", "3", "--set", "simulate.n_motion_pairs=1",
                                 "--set", "simulate.mic_rate_hz=8000", *FAST[:-2]])
    assert result.exit_code == 0, result.output
    assert "[2/2] S02.h5" in result.output
    rows = list(csv.DictReader((out / "manifest.csv").open()))
    assert [r["subject_id"] for r in rows] == ["S01", "S02"]
    for r in rows:
        validate_session(out / r["file"])


def test_help_lists_both_commands():
    result = runner.invoke(app, ["simulate", "--help"])
    assert result.exit_code == 0
    assert "session" in result.output and "cohort" in result.output


def test_session_out_must_be_a_session_file_name(tmp_path):
    out = tmp_path / "s.txt"
    result = runner.invoke(app, ["simulate", "session", "--out", str(out)])
    assert result.exit_code == 1
    assert result.stderr.strip() == (f"vag: error: {out}: a session file ends in .h5 or "
                                     ".hdf5 (vag batch looks for those)")
    assert not out.exists()
