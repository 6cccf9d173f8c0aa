"""The ``vag`` command ends without the interpreter's teardown (`vag.cli.main._exit`), and
loses nothing by it: exit codes, stdout and stderr in full, `atexit` functions, threads."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SAMPLES = Path(__file__).resolve().parents[2] / "sample_recordings"


def _vag(*args: str, code: str | None = None) -> subprocess.CompletedProcess[str]:
    """``python -m vag ARGS``, or `code` run before `main()` with ``sys.argv`` set."""
    if code is None:
        command = [sys.executable, "-m", "vag", *args]
    else:
        command = [sys.executable, "-c", f"import sys\n{code}\nsys.argv = ['vag', "
                   f"*{list(args)!r}]\nfrom vag.cli.main import main\nmain()"]
    return subprocess.run(command, capture_output=True, text=True, timeout=300)


def test_success_prints_everything_and_exits_0(tmp_path):
    out = tmp_path / "out"
    done = _vag("process", str(SAMPLES / "old_none.h5"), "--out", str(out), "--no-report",
                "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)  # the whole JSON, flushed before the end
    assert summary == json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize(("args", "code", "message"), [
    (("process", "no_such.h5"), 1, "no_such.h5"),
    (("process", "--no-such-option"), 2, "No such option"),
])
def test_errors_keep_their_exit_code_and_message(args, code, message):
    done = _vag(*args)
    assert done.returncode == code
    assert message in done.stderr


def test_atexit_functions_still_run(tmp_path):
    mark = tmp_path / "ran"
    done = _vag("--version", code=f"import atexit\natexit.register("
                f"lambda: open({str(mark)!r}, 'w').write('ran'))")
    assert done.returncode == 0 and done.stdout.startswith("vag ")
    assert mark.read_text() == "ran"


def test_a_running_thread_is_waited_for(tmp_path):
    """With a thread still working the usual exit runs, which waits for it."""
    mark = tmp_path / "thread"
    done = _vag("--version", code=(
        "import threading, time\n"
        "def late():\n"
        "    time.sleep(0.5)\n"
        f"    open({str(mark)!r}, 'w').write('done')\n"
        "threading.Thread(target=late).start()"))
    assert done.returncode == 0
    assert mark.read_text() == "done"
