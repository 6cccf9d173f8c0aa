"""The report on the real pipeline's output: session file -> vag process -> report."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest

import vag._fork
from vag.config import load_config
from vag.io import Calibration, StreamData, StreamInfo, Subject, write_session


def _session(path, *, speeds_deg_s=(4.0, 20.0, 12.0, 20.0), goniometer=True):
    """Up/down motions 90 <-> 10 deg; the slow ones carry 219 Hz slip transients."""
    rng = np.random.default_rng(1)
    fs, fg = 8000.0, 500.0
    knots_t, knots_a, slips = [0.0, 0.5], [90.0, 90.0], []
    t, a = 0.5, 90.0
    for k, v in enumerate(speeds_deg_s):
        target = 10.0 if k % 2 == 0 else 90.0
        dur = abs(target - a) / v
        if v < 9.5:
            slips.extend(np.arange(t + 0.05, t + dur - 0.05, 0.012))
        t, a = t + dur, target
        knots_t += [t, t + 0.5]
        knots_a += [a, a]
        t += 0.5
    tm = np.arange(int(t * fs)) / fs
    wn, xi = 2 * np.pi * 219.0, 0.27
    tau = np.arange(int(0.02 * fs)) / fs
    shape = 0.05 * np.exp(-xi * wn * tau) * np.sin(wn * np.sqrt(1 - xi**2) * tau)
    mic = 0.002 * rng.standard_normal(tm.size)
    for s in slips:
        i = round(s * fs)
        mic[i:i + shape.size] += shape[: mic.size - i]
    tg = np.arange(int(t * fg)) / fg
    volts = 0.2 + 0.04 * np.interp(tg, knots_t, knots_a)
    write_session(
        path, subject=Subject("E2E", age_years=61.0, sex="M", knee="right"),
        mic=StreamData(mic.astype(np.float32), StreamInfo(rate=fs, unit="V")),
        goniometer=StreamData(volts.astype(np.float32), StreamInfo(rate=fg, unit="V"))
        if goniometer else None,
        calibration=Calibration(volts=[0.2, 2.0, 3.8], degrees=[0.0, 45.0, 90.0])
        if goniometer else None)
    return path


@pytest.mark.parametrize("goniometer", [True, False])
def test_process_then_report(tmp_path, goniometer):
    from vag.pipeline import process_session, write_outputs
    from vag.report import write_subject_report

    session = _session(tmp_path / "s.h5", goniometer=goniometer)
    config = load_config()
    out = write_outputs(process_session(session, config=config), tmp_path / "out",
                        also=write_subject_report)
    html = (out / "report.html").read_text()
    figures = sorted(p.name for p in (out / "figures").iterdir())
    if goniometer:
        assert figures == ["fig1_session.png", "fig2_burst.png", "fig3_velocity.png"]
        assert "<strong>yes</strong>: 1 of 2 upward motions" in html
        assert "the mean sliding velocity of the motion holding the burst" in html
    else:
        assert figures == ["fig1_session.png", "fig2_burst.png"]
        assert "over the whole recording; no goniometer" in html
    assert len(re.findall(r'<img src="data:image/png;base64,', html)) == len(figures)
    assert "subject E2E" in html
    # Rebuilding from the files gives the same page (the pipeline's call and `vag report`).
    assert write_subject_report(out).read_text() == html


def test_simulate_process_report(tmp_path):
    """The package's own simulator -> vag process -> the report, through the CLI."""
    from typer.testing import CliRunner

    from vag.cli.main import app
    from vag.simulate import simulate_session

    session = simulate_session(tmp_path / "sim.h5", seed=3, n_motion_pairs=2,
                               velocities_deg_s=[5.0, 16.0], mic_rate_hz=8000.0)
    runner = CliRunner()
    result = runner.invoke(app, ["process", str(session), "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    out = tmp_path / "out"
    html = (out / "report.html").read_text()
    assert sorted(p.name for p in (out / "figures").iterdir()) == [
        "fig1_session.png", "fig2_burst.png", "fig3_velocity.png"]
    assert re.search(r"<strong>yes</strong>: [12] of 2 upward motions", html)
    # The burst's motion is the slow one (5 deg/s = 3.08 mm/s): the model runs there.
    assert re.search(r"sliding velocity of (2\.[5-9]|3\.[0-4])\d mm/s", html)
    result = runner.invoke(app, ["report", str(out)])
    assert result.exit_code == 0, result.output
    assert (out / "report.html").read_text() == html


@pytest.mark.skipif(not vag._fork.FORK_OK, reason="forks on Linux only")
def test_process_draws_the_same_report_on_a_standby(tmp_path, monkeypatch):
    """`vag process` with several CPUs draws the report in a forked standby process, its
    figures side by side: the same bytes as with one CPU (drawn in turn, here), as for a
    long session (drawn here) and as when the standby fails to get ready (drawn here)."""
    from typer.testing import CliRunner

    import vag._fork
    import vag.cli.process
    import vag.pipeline.process
    from vag.cli.main import app
    from vag.simulate import simulate_session

    session = simulate_session(tmp_path / "sim.h5", seed=3, n_motion_pairs=2,
                               velocities_deg_s=[5.0, 16.0], mic_rate_hz=8000.0)
    stamp = re.compile(rb"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ")  # when it was processed
    runs = {}

    def broken() -> None:
        raise ImportError("no matplotlib here")

    _PID_LOG[:] = [tmp_path / "pids.txt"]
    monkeypatch.setattr(vag.cli.process, "_write_report", _write_report_logged)
    for name, cpus, preload in [("one cpu", 1, None), ("standby", 2, None),
                                ("long session", 2, None), ("broken standby", 2, broken)]:
        monkeypatch.setattr(vag._fork, "available_cpus", lambda cpus=cpus: cpus)
        # A session this long (here: any) is drawn here, in turn: the memory of the whole.
        monkeypatch.setattr(vag.pipeline.process, "LONG_SESSION_SAMPLES",
                            1000 if name == "long session" else 12_000_000)
        if preload is not None:
            monkeypatch.setattr(vag.cli.process, "_preload_report", preload)
        out = tmp_path / name
        result = CliRunner().invoke(app, ["process", str(session), "--out", str(out)])
        assert result.exit_code == 0, result.output
        runs[name] = {p.relative_to(out).as_posix(): stamp.sub(b"T", p.read_bytes())
                      for p in sorted(out.rglob("*")) if p.is_file()}
    assert len(runs["one cpu"]) == 8  # 4 outputs, report.html and 3 figures
    assert runs["standby"] == runs["one cpu"] == runs["long session"] == runs["broken standby"]
    drawn_by = [int(line) for line in (tmp_path / "pids.txt").read_text().split()]
    assert [pid == os.getpid() for pid in drawn_by] == [True, False, True, True]


#: Where `_write_report_logged` appends the pid of the process that draws a report.
_PID_LOG: list = []


def _write_report_logged(folder, **kwargs):
    """`vag.cli.process._write_report`, noting which process ran it (a module-level
    function: the standby gets it by reference, pickled)."""
    from vag.report import write_subject_report

    with open(_PID_LOG[0], "a") as log:
        log.write(f"{os.getpid()}\n")
    return write_subject_report(folder, **kwargs)
