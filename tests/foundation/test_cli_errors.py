"""What every command does when the system refuses (one line, exit 1), and JSON output."""

from __future__ import annotations

import gc
import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from vag.cli._common import _os_error_text, imports_frozen, json_text
from vag.cli.main import app

runner = CliRunner()


@pytest.mark.parametrize("command", [
    ["simulate", "session", "--out", "{bad}/s.h5", "--motions", "1", "--mic-rate", "8000"],
    ["simulate", "cohort", "--out", "{bad}/co", "--subjects", "1"],
    ["model", "simulate", "--out", "{bad}/m", "--duration", "0.01"],
    ["model", "bifurcation", "--sweep", "xi=0.1:0.5:3", "--out", "{bad}/sw"],
])
def test_an_output_the_system_refuses_is_one_line_naming_it(tmp_path, command):
    blocker = tmp_path / "file.txt"  # a path below a file: refused even for root
    blocker.write_text("x")
    args = [a.replace("{bad}", str(blocker)) for a in command]
    res = runner.invoke(app, args)
    assert res.exit_code == 1, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"vag: error: {blocker}"), lines
    # mkdir says "File exists" for a file on the way, open() "Not a directory".
    assert lines[0].endswith(("Not a directory", "File exists")), lines[0]


def test_a_temporary_name_in_an_error_is_shown_as_its_target(tmp_path):
    temp = tmp_path / ".x.h5.some-host~4242.k3j_9x2a.tmp.h5"
    exc = PermissionError(13, "Permission denied", str(temp))
    assert _os_error_text(exc) == f"{tmp_path / 'x.h5'}: Permission denied"
    assert _os_error_text(OSError(28, "No space left on device")) == "No space left on device"


def test_json_has_no_infinity_or_nan():
    text = json_text({"a": math.inf, "b": [np.float64("nan"), 1.5], "c": np.array([np.inf]),
                      "d": (np.float32(2.0),)})
    assert json.loads(text) == {"a": None, "b": [None, 1.5], "c": [None], "d": [2.0]}
    assert "Infinity" not in text and "NaN" not in text


_PIPE_PROBE = """
import os, sys
from vag.cli._common import handle_errors

@handle_errors
def command(which):
    if which == "stdout":
        for _ in range(2000):
            sys.stdout.write("x" * 1000 + "\\n")
        sys.stdout.flush()
    else:  # a pipe to a worker process breaks; our stdout is fine
        r, w = os.pipe()
        os.close(r)
        os.write(w, b"x")

try:
    command(sys.argv[1])
except SystemExit as exc:
    sys.exit(exc.code)
except BaseException as exc:  # typer.Exit
    sys.exit(getattr(exc, "exit_code", 99))
"""


def test_a_closed_stdout_is_quiet_but_another_broken_pipe_is_an_error(tmp_path):
    import subprocess
    import sys

    script = tmp_path / "probe.py"
    script.write_text(_PIPE_PROBE)
    # stdout read by a reader that goes away at once (`vag ... | head -c 1`).
    proc = subprocess.Popen([sys.executable, str(script), "stdout"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.read(1)
    proc.stdout.close()
    stderr = proc.stderr.read().decode()
    assert proc.wait() == 1 and stderr == ""
    res = subprocess.run([sys.executable, str(script), "other"], capture_output=True, text=True)
    assert res.returncode == 1
    assert res.stderr.strip() == "vag: error: Broken pipe"


def test_imports_frozen_gives_the_objects_back_even_after_an_error():
    assert gc.get_freeze_count() == 0
    with pytest.raises(RuntimeError, match="inside"), imports_frozen():
        assert gc.get_freeze_count() > 0
        raise RuntimeError("inside")
    assert gc.get_freeze_count() == 0
