"""`vag --help`, `vag --version`, `vag info` as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
from typer.testing import CliRunner

from vag import __version__
from vag.cli.main import app

runner = CliRunner()


def contract_file(path: Path) -> Path:
    """Written with plain h5py, to the contract, as another program would."""
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "vag-session"
        f.attrs["format_version"] = "1.0"
        s = f.create_group("subject")
        s.attrs["subject_id"] = "LYON-03"
        s.attrs["age_years"] = 27.0
        s.attrs["sex"] = "F"
        s.attrs["knee"] = "right"
        m = f.create_dataset("acquisition/mic", data=np.linspace(-0.5, 0.25, 20000,
                                                                 dtype=np.float32))
        m.attrs["rate"] = 20000.0
        m.attrs["unit"] = "V"
        m.attrs["device"] = "PCB 130D21 + 482C15 via Handyscope HS5"
        g = f.create_dataset("acquisition/goniometer", data=np.linspace(3.19, 0.4, 1000))
        g.attrs["rate"] = 1000.0
        g.attrs["unit"] = "V"
        f["calibration/goniometer/volts"] = [0.40, 3.19]
        f["calibration/goniometer/degrees"] = [0.0, 90.0]
    return path


def test_help_and_version():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0 and "info" in result.output
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == f"vag {__version__}"


def test_python_dash_m_vag_works():
    out = subprocess.run([sys.executable, "-m", "vag", "--version"], capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == f"vag {__version__}"


def test_info_prints_contents(tmp_path):
    path = contract_file(tmp_path / "s.h5")
    result = runner.invoke(app, ["info", str(path)])
    assert result.exit_code == 0, result.output
    out = result.output
    assert "LYON-03" in out and "age 27 y" in out and "knee right" in out
    assert "20000" in out and "1.000" in out  # rate and duration
    assert "-0.5 .. 0.25" in out  # mic range
    assert "0.4 V = 0 deg, 3.19 V = 90 deg" in out
    assert "validation: passed" in out


def test_info_json(tmp_path):
    path = contract_file(tmp_path / "s.h5")
    result = runner.invoke(app, ["info", str(path), "--json"])
    assert result.exit_code == 0
    data = json.loads(result.stdout)
    assert data["subject"]["subject_id"] == "LYON-03"
    assert data["streams"]["mic"]["rate_hz"] == 20000.0
    assert data["streams"]["goniometer"]["duration_s"] == 1.0
    assert data["streams"]["mic"]["minimum"] == -0.5
    assert data["calibration"]["degrees"] == [0.0, 90.0]
    assert data["valid"] is True


def test_info_reports_failed_validation(tmp_path):
    path = contract_file(tmp_path / "s.h5")
    with h5py.File(path, "a") as f:
        f["acquisition/mic"][100] = np.nan
    result = runner.invoke(app, ["info", str(path), "--json"])
    assert result.exit_code == 1
    data = json.loads(result.stdout)
    assert data["valid"] is False
    assert "non-finite sample at index 100" in data["problem"]


def test_user_errors_are_one_line_exit_1(tmp_path):
    for args, message in [
        (["info", str(tmp_path / "missing.h5")], "missing.h5: no such file"),
        (["info", str(tmp_path)], "is a directory, not a session file"),
    ]:
        result = runner.invoke(app, args)
        assert result.exit_code == 1
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("vag: error: ") and message in lines[0]
        assert "Traceback" not in result.output


def test_usage_error_exit_2():
    result = runner.invoke(app, ["info"])
    assert result.exit_code == 2
    result = runner.invoke(app, ["no-such-command"])
    assert result.exit_code == 2


def test_broken_file_no_traceback_via_console_script(tmp_path):
    bad = tmp_path / "junk.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(range(256)) * 10)
    out = subprocess.run([sys.executable, "-m", "vag", "info", str(bad)], capture_output=True,
                         text=True)
    assert out.returncode == 1
    assert out.stderr.count("\n") == 1 and "Traceback" not in out.stderr
    assert "junk.h5" in out.stderr


def test_info_says_unknown_for_a_missing_age(tmp_path):
    path = contract_file(tmp_path / "s.h5")
    with h5py.File(path, "a") as f:
        f["subject"].attrs["age_years"] = float("nan")
    result = runner.invoke(app, ["info", str(path)])
    assert result.exit_code == 0, result.output
    assert "subject LYON-03: age unknown, sex F" in result.output
