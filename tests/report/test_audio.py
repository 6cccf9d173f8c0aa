"""Listening: the report's audio players and `vag listen`, from a real processed session.

A simulated session (8 kHz, two motion pairs, one slow enough to stick-slip) is processed
once by the pipeline; the tests read the players back out of report.html.
"""

from __future__ import annotations

import base64
import io
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import soundfile as sf
from typer.testing import CliRunner

from vag.cli.main import app
from vag.report import audio, write_subject_report

_SRC = re.compile(r'<audio controls preload="(?:metadata|none)" src="data:audio/wav;base64,'
                  r'([A-Za-z0-9+/=]+)" data-(motion|model)="(\d+)"')


@pytest.fixture(scope="module")
def processed(tmp_path_factory) -> Path:
    from vag.config import load_config
    from vag.pipeline.outputs import write_outputs
    from vag.pipeline.process import process_session
    from vag.simulate import simulate_session

    tmp = tmp_path_factory.mktemp("listen")
    session = simulate_session(tmp / "sim.h5", seed=3, n_motion_pairs=2,
                               velocities_deg_s=[4.0, 16.0], mic_rate_hz=8000.0)
    out = tmp / "out"
    write_outputs(process_session(session, config=load_config()), out,
                  also=write_subject_report)
    return out


def players_of(html: str) -> dict[tuple[str, int], tuple[np.ndarray, int]]:
    found = {}
    for data, kind, motion in _SRC.findall(html):
        samples, rate = sf.read(io.BytesIO(base64.b64decode(data)))
        found[kind, int(motion)] = (samples, rate)
    return found


def test_each_motion_has_a_player_of_its_duration(processed):
    html = (processed / "report.html").read_text()
    motions = pd.read_csv(processed / "motions.csv")
    players = players_of(html)
    assert {m for kind, m in players if kind == "motion"} == set(motions["motion"])
    for _, row in motions.iterrows():
        samples, rate = players["motion", int(row["motion"])]
        assert rate == audio.AUDIO_RATE_HZ
        # Within one audio sample of the motion (the audio is floor(duration x rate) long).
        assert -1e-9 <= row["t_end_s"] - row["t_start_s"] - samples.size / rate < 1 / rate
        assert np.max(np.abs(samples)) == pytest.approx(audio.PEAK_FULL_SCALE, abs=1e-4)
    assert "media-src data:" in html and "Listen</h2>" in html


def test_slips_are_marked_and_the_model_plays_below_its_critical_velocity(processed):
    html = (processed / "report.html").read_text()
    motions = pd.read_csv(processed / "motions.csv")
    events = pd.read_csv(processed / "events.csv")
    players = players_of(html)
    for _, row in motions.iterrows():
        n = int(((events["time_s"] >= row["t_start_s"]) & (events["time_s"] < row["t_end_s"]))
                .sum())
        block = html[html.index(f'id="motion-{int(row["motion"])}"'):]
        block = block[:block.index("</div>")]
        assert f"{n} slips marked" in block
        ticks = re.search(r'<path d="([^"]*)" stroke="#D55E00"', block)[1]
        assert ticks.count("M") == n
        # The model stick-slips at 4 deg/s (2.46 mm/s) and slides steadily at 16 deg/s.
        slow = row["mean_angular_velocity_deg_s"] < 9.5
        assert (("model", int(row["motion"])) in players) == slow
        if not slow:
            assert "no slip train (the model slides steadily" in block
    samples, rate = next(v for k, v in players.items() if k[0] == "model")
    assert samples.size == audio.MODEL_MAX_S * rate


def test_the_process_outputs_are_not_changed_and_rebuilding_is_identical(processed):
    before = {n: (processed / n).read_bytes() for n in ("motions.csv", "events.csv",
                                                       "summary.json", "report.html")}
    write_subject_report(processed)
    after = {n: (processed / n).read_bytes() for n in before}
    assert after == before


def test_without_the_input_session_a_note_says_why(processed, tmp_path):
    copy = tmp_path / "moved"
    shutil.copytree(processed, copy)
    summary = (copy / "summary.json").read_text()
    (copy / "summary.json").write_text(re.sub(r'"input": "[^"]*"', '"input": "gone.h5"',
                                              summary))
    html = write_subject_report(copy).read_text()
    assert "<audio" not in html
    assert "no audio players: the input session gone.h5 is not found" in html


def test_a_changed_input_session_gives_no_audio(processed, tmp_path):
    import json

    summary = json.loads((processed / "summary.json").read_text())
    changed = tmp_path / "sim.h5"
    shutil.copy(summary["input"], changed)
    with open(changed, "ab") as fh:
        fh.write(b"\0")
    copy = tmp_path / "out"
    shutil.copytree(processed, copy)
    text = (copy / "summary.json").read_text().replace(summary["input"], str(changed))
    (copy / "summary.json").write_text(text)
    html = write_subject_report(copy).read_text()
    assert "<audio" not in html and "has changed since it was processed" in html


def test_the_budget_is_shared_so_every_motion_keeps_a_player(processed, tmp_path,
                                                              monkeypatch):
    copy = tmp_path / "out"
    shutil.copytree(processed, copy)
    motions = pd.read_csv(processed / "motions.csv")
    monkeypatch.setattr(audio, "MAX_TOTAL_S", 8.0)  # trains: 2 s in all; motions 1.5 s each
    html = write_subject_report(copy).read_text()
    players = players_of(html)
    lengths = {m: s.size / r for (kind, m), (s, r) in players.items() if kind == "motion"}
    assert sorted(lengths) == list(motions["motion"])
    for length in lengths.values():
        assert length == pytest.approx(1.5, abs=1 / audio.AUDIO_RATE_HZ)
    model = [s.size / r for (kind, _), (s, r) in players.items() if kind == "model"]
    assert model and model == [min(2.0, 0.25 * 8.0 / len(model))] * len(model)
    assert sum(lengths.values()) + sum(model) <= 8.0
    assert "the first 1.5 s" in html
    assert f"motions {', '.join(map(str, motions['motion']))} play their first 1.5 s" in html


def test_share_budget():
    np.testing.assert_allclose(audio.share_budget(np.array([1.0, 10, 10]), 30), [1, 10, 10])
    np.testing.assert_allclose(audio.share_budget(np.array([1.0, 10, 10]), 9), [1, 4, 4])
    np.testing.assert_allclose(audio.share_budget(np.array([100.0, 1]), 1000, cap_s=60),
                               [60, 1])
    assert audio.share_budget(np.zeros(0), 5).size == 0


def test_listen_writes_the_motion_at_the_mic_rate_and_slows_it(processed, tmp_path,
                                                               monkeypatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    motions = pd.read_csv(processed / "motions.csv")
    row = motions.iloc[0]
    result = runner.invoke(app, ["listen", str(processed), "--motion", "1"])
    assert result.exit_code == 0, result.output
    normal = tmp_path / f"{processed.name}_motion_1.wav"
    info = sf.info(normal)
    assert info.samplerate == 8000
    assert abs(info.frames - (row["t_end_s"] - row["t_start_s"]) * 8000) < 1
    result = runner.invoke(app, ["listen", str(processed), "--motion", "1", "--speed", "0.5",
                                 "--out", "slow.wav"])
    assert result.exit_code == 0, result.output
    slow, rate = sf.read(tmp_path / "slow.wav")
    assert rate == 4000  # same samples at half the rate: twice as long, an octave lower
    np.testing.assert_array_equal(slow, sf.read(normal)[0])
    assert "at speed 0.5" in result.output


@pytest.mark.parametrize(("args", "message"), [
    (["--motion", "99"], r"no motion 99; motions: 1-4"),
    (["--motion", "1", "--speed", "0"], r"--speed must be between 0\.05 and 4, is 0\.0"),
])
def test_listen_errors_are_one_line(processed, args, message):
    result = CliRunner().invoke(app, ["listen", str(processed), *args])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and re.search(message, lines[0]), result.output


def test_waveform_and_marks_stay_in_their_box():
    rng = np.random.default_rng(0)
    path = audio.waveform_path(rng.uniform(-1, 1, 5000), width=300, height=40)
    numbers = [float(v) for v in re.findall(r"[-\d.]+", path)]
    assert path.count("M") == 300 and min(numbers) >= 0 and max(numbers) <= 300
    assert audio.waveform_path(np.zeros(0)) == ""
    marks = audio.slip_marks(np.array([0.5, 1.0, 2.9, 3.5]), t_start_s=1.0, span_s=2.0)
    assert marks == "M0.0 0V6 M285.0 0V6"


def test_listen_play_without_a_player_says_so_after_writing(processed, tmp_path,
                                                            monkeypatch):
    import vag.cli.listen as cli_listen

    monkeypatch.setattr(cli_listen.shutil, "which", lambda name: None)
    out = tmp_path / "m1.wav"
    result = CliRunner().invoke(app, ["listen", str(processed), "--motion", "1", "--out",
                                      str(out), "--play"])
    assert result.exit_code == 1
    assert result.output.strip().splitlines()[-1] == (
        f"vag: error: no audio player found (aplay, paplay, afplay, ffplay); the file is "
        f"written: {out}")
    assert sf.info(out).samplerate == 8000


@pytest.mark.parametrize("rate_hz", [8000, 20000, 44100])
def test_wav_bytes_are_libsndfiles(rate_hz):
    """`audio.wav_bytes` writes what soundfile (libsndfile 1.2) wrote for the same samples:
    random samples, every 16-bit step and half step, the clipped ends, empty input."""
    rng = np.random.default_rng(16)
    steps = np.arange(-32768 * 2, 32768 * 2 + 1) / 65536.0
    cases = [np.zeros(0), np.zeros(1), rng.uniform(-1.0, 1.0, 300_001), steps,
             steps + 1e-9, steps - 1e-9, rng.normal(0.0, 0.4, 50_000),
             np.array([1.0, -1.0, 1.5, -1.5, -0.0, 2.0 ** -31, -(2.0 ** -31), 2.0 ** -32,
                       -(2.0 ** -32), 1.0 - 1e-12, -1.0 + 1e-12])]
    for samples in cases:
        buf = io.BytesIO()
        sf.write(buf, np.clip(samples, -1.0, 1.0), rate_hz, format="WAV", subtype="PCM_16")
        assert audio.wav_bytes(samples, rate_hz) == buf.getvalue(), samples.size
