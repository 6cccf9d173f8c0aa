"""Listening to the motions: each motion's band-passed microphone as audio, and the model's.

The report embeds, per motion, the microphone of that motion (read from the input session
that summary.json names, checked against its recorded sha256), band-passed as the
detector band-passes it (``[detect]`` band and order, zero phase), resampled to
`AUDIO_RATE_HZ` and normalised to a peak of `PEAK_FULL_SCALE`, as 16-bit WAV in a data URI,
with the detected slips marked on a small waveform; and the model's slip train at the
motion's mean sliding velocity (`model_slip_train`): the patella's acceleration x'' of the
exact model, band-passed the same way.

Budget: at 8 kHz, 16 bit, mono, one second of audio is 16 kB, 21.3 kB as base64. At most
`MAX_MOTION_S` of each motion is embedded, and `MAX_TOTAL_S` of audio over the report,
the model's trains (`MODEL_MAX_S` each, at most `MODEL_SHARE` of it together) included:
at most 3.4 MB of base64 audio whatever the session's length. When the motions do not
fit, every motion still gets a player, of an equal share of the rest (`share_budget`);
`vag listen` gives any motion whole. A 2-minute session's report is about 3 MB
(docs/reports.md gives the measured sizes).
"""

from __future__ import annotations

import base64
import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vag._json import finite_or_none as _float  # None for null, NaN or not a number
from vag._summary import SessionSummary
from vag.errors import VagError

#: Sample rate of the embedded audio, Hz: above twice the detector band's 3 kHz top.
AUDIO_RATE_HZ = 8000
#: Longest stretch of one motion embedded, s.
MAX_MOTION_S = 60.0
#: Most audio (motions and model trains) embedded in one report, s (3.4 MB as base64 WAV).
MAX_TOTAL_S = 160.0
#: Length of each model slip train, s.
MODEL_MAX_S = 2.0
#: Largest share of `MAX_TOTAL_S` that the model's trains take together.
MODEL_SHARE = 0.25
#: Peak of the normalised audio, of full scale (-1 dBFS).
PEAK_FULL_SCALE = 10 ** (-1 / 20)
#: Signal read beyond each end of a motion so the filter's edges fall outside it, s.
PAD_S = 0.05
#: Columns of the waveform drawn under each player.
WAVEFORM_BINS = 300


@dataclass(frozen=True)
class MotionAudio:
    """One motion's audio and its waveform.

    Attributes
    ----------
    samples : np.ndarray [shape=(n,), float]
        Band-passed microphone, normalised to `PEAK_FULL_SCALE` (0 for silence).
    rate_hz : int
    t_start_s, duration_s : float
        Session time of the first sample and the motion's duration, s.
    truncated : bool
        Whether the motion was longer than what was taken.
    gain : float
        Normalisation factor applied (audio = gain x band-passed mic in its unit).
    """

    samples: np.ndarray
    rate_hz: int
    t_start_s: float
    duration_s: float
    truncated: bool
    gain: float

    @property
    def audio_duration_s(self) -> float:
        """Length of the audio, s (n / rate)."""
        return self.samples.size / self.rate_hz


def find_input_session(outputs: Any) -> tuple[Path | None, str | None]:
    """The input session of a `vag process` output, or None and the reason it is unusable.

    The path in summary.json ``input`` is tried as written and relative to the output
    folder; the file must have the sha256 recorded (the audio must be what was counted).
    """
    from vag._hashing import file_sha256

    s = outputs.summary
    name = s.get("input")
    if not name:
        return None, "summary.json names no input session"
    candidates = [Path(name), outputs.out_dir / name, outputs.out_dir.parent / Path(name).name]
    path = next((p for p in candidates if p.is_file()), None)
    if path is None:
        return None, f"the input session {name} is not found"
    recorded = s.get("input_sha256")
    if recorded and file_sha256(path) != recorded:
        return None, f"the input session {path} has changed since it was processed"
    return path, None


def bandpass(x: np.ndarray, sampling_rate: float, *, low_hz: float, high_hz: float,
             order: int) -> np.ndarray:
    """Zero-phase Butterworth band-pass, as the detector's, the top clamped to 0.45 x rate."""
    from scipy import signal

    from vag.pipeline.detectors._engine import _butter_sos

    high = min(high_hz, 0.45 * sampling_rate)
    if x.size < 3 * (2 * order + 1) or not low_hz < high:
        return np.zeros_like(x, dtype=float)
    # The detector's cached design (a copy): every motion and model train of a report
    # uses the same two.
    sos = _butter_sos(order, float(low_hz), float(high), float(sampling_rate))
    padlen = min(x.size - 1, 3 * (2 * sos.shape[0] + 1))
    return signal.sosfiltfilt(sos, np.asarray(x, dtype=float), padlen=padlen)


def resample_to(x: np.ndarray, rate: float, target_hz: int, *, t0_s: float,
                duration_s: float, x_t0_s: float) -> np.ndarray:
    """Samples at `target_hz` from `t0_s` over `duration_s` of a signal `x` at `rate`
    that starts at `x_t0_s` (linear interpolation: `x` is band-limited well below)."""
    n = max(0, math.floor(duration_s * target_hz + 1e-9))
    t = t0_s + np.arange(n) / target_hz
    src = x_t0_s + np.arange(x.size) / rate
    return np.interp(t, src, x) if x.size else np.zeros(n)


def _normalise(y: np.ndarray) -> tuple[np.ndarray, float]:
    peak = float(np.max(np.abs(y))) if y.size else 0.0
    gain = PEAK_FULL_SCALE / peak if peak > 0 else 0.0
    return y * gain, gain


def motion_audio(session: Any, motion: Any, *, detect: Any,
                 rate_hz: int | None = AUDIO_RATE_HZ,
                 max_s: float | None = MAX_MOTION_S) -> MotionAudio:
    """The band-passed microphone of one motion (a row of motions.csv).

    Parameters
    ----------
    session : vag.io.Session
        The input session, open.
    motion : mapping (a row of `ColumnTable.row`, or a pandas Series)
        ``t_start_s``, ``t_end_s``.
    detect : config section [detect]
        ``band_low_hz``, ``band_high_hz``, ``filter_order``.
    rate_hz : int or None
        Audio rate; None keeps the microphone's rate (rounded to whole Hz for WAV).
    max_s : float or None
        Longest stretch taken from the motion's start, s.
    """
    mic = session.mic
    t0, t1 = float(motion["t_start_s"]), float(motion["t_end_s"])
    duration = max(0.0, t1 - t0)
    take = duration if max_s is None else min(duration, max_s)
    fs = mic.rate
    i0 = max(0, math.floor((t0 - PAD_S - mic.starting_time) * fs))
    i1 = min(mic.n_samples, math.ceil((t0 + take + PAD_S - mic.starting_time) * fs) + 1)
    x = mic.read(i0, i1)
    y = bandpass(x - (x.mean() if x.size else 0.0), fs, low_hz=detect.band_low_hz,
                 high_hz=detect.band_high_hz, order=detect.filter_order)
    rate = round(fs) if rate_hz is None else int(rate_hz)
    if rate_hz is None and float(rate) == fs:
        n = max(0, math.floor(take * fs + 1e-9))
        start = round((t0 - mic.starting_time) * fs) - i0
        z = np.zeros(n)
        piece = y[max(0, start):max(0, start) + n]
        z[:piece.size] = piece
    else:
        z = resample_to(y, fs, rate, t0_s=t0, duration_s=take,
                        x_t0_s=mic.starting_time + i0 / fs)
    z, gain = _normalise(z)
    return MotionAudio(z, rate, t0, duration, take < duration, gain)


def model_slip_train(params: Any, *, velocity_mm_s: float, detect: Any,
                     duration_s: float = MODEL_MAX_S,
                     rate_hz: int = AUDIO_RATE_HZ) -> np.ndarray | None:
    """The model's patella acceleration at a constant sliding velocity, band-passed as the
    microphone is and normalised; None when the model slides steadily (no slip)."""
    from vag.model import simulate_exact

    if not (math.isfinite(velocity_mm_s) and velocity_mm_s > 0):
        return None
    solution = simulate_exact(params, velocity_m_s=velocity_mm_s * 1e-3,
                              duration_s=duration_s + PAD_S)
    if len(solution.breakaway_times_s) < 2:
        return None
    t = np.arange(math.floor((duration_s + PAD_S) * rate_hz)) / rate_hz
    _, _, xdd = solution.sample(t)
    y = bandpass(np.asarray(xdd, dtype=float), rate_hz, low_hz=detect.band_low_hz,
                 high_hz=detect.band_high_hz, order=detect.filter_order)
    return _normalise(y[t >= PAD_S][:round(duration_s * rate_hz)])[0]


def wav_bytes(samples: np.ndarray, rate_hz: int) -> bytes:
    """16-bit PCM mono WAV of `samples` in [-1, 1] (clipped to it).

    The bytes libsndfile (1.2, through soundfile) writes for these samples, without
    loading it (~50 ms of a report's imports): the 44-byte RIFF header, then each sample
    as libsndfile converts a double, rounded to a 32-bit integer at 2^31 full scale,
    then its top 16 bits (`tests/report/test_audio.py` compares the two).
    """
    x = np.clip(np.asarray(samples, dtype=float).ravel(), -1.0, 1.0)
    wide = np.rint(x * 2.0 ** 31)
    wide[np.isnan(wide)] = -2.0 ** 31  # what lrint gives for NaN on x86-64
    pcm = (np.minimum(wide, 2.0 ** 31 - 1).astype(np.int64) >> 16).astype("<i2")
    data, rate = pcm.tobytes(), int(rate_hz)
    return b"".join((b"RIFF", struct.pack("<I", 36 + len(data)), b"WAVEfmt ",
                     struct.pack("<IHHIIHH", 16, 1, 1, rate, 2 * rate, 2, 16),
                     b"data", struct.pack("<I", len(data)), data))


def data_uri(samples: np.ndarray, rate_hz: int) -> str:
    """A ``data:audio/wav;base64,...`` URI of `samples`."""
    return "data:audio/wav;base64," + base64.b64encode(wav_bytes(samples, rate_hz)).decode()


def waveform_path(samples: np.ndarray, *, width: int = WAVEFORM_BINS,
                  height: float = 40.0) -> str:
    """An SVG path (min/max bars, one per column) of `samples` in a width x height box."""
    if samples.size == 0:
        return ""
    n = min(width, samples.size)
    edges = np.linspace(0, samples.size, n + 1).astype(int)
    lo = np.minimum.reduceat(samples, edges[:-1])
    hi = np.maximum.reduceat(samples, edges[:-1])
    mid = height / 2
    scale = width / n
    top = mid - hi * mid
    bottom = np.maximum(mid - lo * mid, top + 0.5)  # a silent column still shows a dot
    return " ".join(f"M{(k + 0.5) * scale:.1f} {a:.1f}V{b:.1f}"
                    for k, (a, b) in enumerate(zip(top, bottom, strict=True)))


def slip_marks(times_s: np.ndarray, *, t_start_s: float, span_s: float,
               width: int = WAVEFORM_BINS) -> str:
    """An SVG path of a tick per slip time inside ``[t_start_s, t_start_s + span_s)``."""
    if span_s <= 0:
        return ""
    x = (np.asarray(times_s, dtype=float) - t_start_s) / span_s * width
    x = x[(x >= 0) & (x < width)]
    return " ".join(f"M{v:.1f} 0V6" for v in x)


def unusable(reason: str) -> VagError:
    """The error of an output whose audio cannot be made (for `vag listen`)."""
    return VagError(f"no audio: {reason}")


def share_budget(durations_s: np.ndarray, budget_s: float, *,
                 cap_s: float = MAX_MOTION_S) -> np.ndarray:
    """Seconds of audio per motion: each its whole duration (at most `cap_s`) when they fit
    in `budget_s`, else an equal share, the motions shorter than it keeping their own
    length (water-filling), so every motion gets a player."""
    d = np.minimum(np.maximum(np.asarray(durations_s, dtype=float), 0.0), cap_s)
    if d.sum() <= budget_s:
        return d
    ordered, spent = np.sort(d), 0.0
    level = 0.0
    for i, value in enumerate(ordered):
        rest = ordered.size - i
        if spent + value * rest >= budget_s:
            level = (budget_s - spent) / rest
            break
        spent += value
    return np.minimum(d, level)


def players(outputs: Any, config: Any, notes: list[str]) -> list[dict[str, Any]]:
    """The report's audio players, one per motion; notes say what is missing and why.

    The budget `MAX_TOTAL_S` is shared: the model's trains first (`MODEL_MAX_S` each, at
    most `MODEL_SHARE` of the budget together), then the motions (`share_budget`).

    Parameters
    ----------
    outputs : vag.report.ProcessOutputs
    config : Config
        ``[detect]`` gives the band, ``[model]`` the model of the slip trains.
    notes : list of str
        Appended to: why there is no audio, or that motions were shortened.
    """
    from vag.errors import VagError as _VagError
    from vag.io import read_session
    from vag.model import ModelParams

    motions = outputs.motions_table
    if not len(motions):
        return []
    path, why = find_input_session(outputs)
    if path is None:
        notes.append(f"no audio players: {why} (rebuild the report where it is, or use "
                     "`vag listen`)")
        return []
    params = ModelParams.from_config(config.model)
    events = (np.asarray(outputs.events_table["time_s"], dtype=float)
              if len(outputs.events_table) else np.zeros(0))
    rows = [motions.row(i) for i in range(len(motions))]
    velocities = [_sliding_mm_s(row, params.sliding_radius_mm) for row in rows]
    trains = [None if v is None else model_slip_train(params, velocity_mm_s=v,
                                                      detect=config.detect)
              for v in velocities]
    n_trains = sum(t is not None for t in trains)
    model_s = min(MODEL_MAX_S, MODEL_SHARE * MAX_TOTAL_S / n_trains) if n_trains else 0.0
    n_model = math.floor(model_s * AUDIO_RATE_HZ)
    durations = np.array([float(r["t_end_s"]) - float(r["t_start_s"]) for r in rows])
    lengths = share_budget(durations, MAX_TOTAL_S - n_trains * n_model / AUDIO_RATE_HZ)
    items = []
    try:
        with read_session(path) as session:
            for row, length, v, train in zip(rows, lengths, velocities, trains, strict=True):
                audio = motion_audio(session, row, detect=config.detect, max_s=length)
                items.append(_item(row, audio, events, v, None if train is None
                                   else train[:n_model], model_s))
    except _VagError as exc:
        notes.append(f"no audio players: {exc}")
        return []
    short = [i["motion"] for i in items if i["truncated"]
             and i["audio_duration_s"] < min(i["duration_s"], MAX_MOTION_S) - 1e-6]
    if short:
        notes.append(f"the report embeds {MAX_TOTAL_S:g} s of audio at most, shared by the "
                     f"motions: motions {', '.join(map(str, short))} play their first "
                     f"{min(lengths):.1f} s or more (`vag listen OUTDIR --motion N` writes "
                     "any motion whole)")
    return items


def _sliding_mm_s(row: dict[str, Any], radius_mm: float) -> float | None:
    v = _float(row.get("mean_sliding_velocity_mm_s"))
    if v is None:
        w = _float(row.get("mean_angular_velocity_deg_s"))
        v = None if w is None else w * math.pi / 180 * radius_mm
    return None if v is None else abs(v)


def _item(row: dict[str, Any], audio: MotionAudio, events: np.ndarray, v: float | None,
          train: np.ndarray | None, model_s: float) -> dict[str, Any]:
    span = audio.audio_duration_s
    inside = events[(events >= audio.t_start_s) & (events < audio.t_start_s + span)]
    return {
        "motion": int(row["motion"]), "direction": str(row.get("direction", "")),
        "t_start_s": audio.t_start_s, "t_end_s": audio.t_start_s + audio.duration_s,
        "duration_s": audio.duration_s, "audio_duration_s": span,
        "truncated": audio.truncated, "n_cycles": row.get("n_cycles"),
        "crepitus": bool(row.get("crepitus")), "n_slips": int(inside.size),
        "src": data_uri(audio.samples, audio.rate_hz),
        "waveform": waveform_path(audio.samples),
        "slips": slip_marks(inside, t_start_s=audio.t_start_s, span_s=span),
        "velocity_mm_s": v,
        "model_src": None if train is None else data_uri(train, AUDIO_RATE_HZ),
        "model_s": model_s,
    }


def write_listening_file(out_dir: str | Path, *, motion: int, speed: float = 1.0,
                         path: str | Path | None = None) -> tuple[Path, MotionAudio]:
    """Write one motion's band-passed microphone as a WAV file for listening (`vag listen`).

    The whole motion at the microphone's own rate (no budget, no resampling), band-passed
    with the processing's ``[detect]`` band. `speed` < 1 plays it slower by writing the
    same samples with a rate of ``speed x`` the microphone's: like a tape played slowly,
    every duration stretches by 1 / `speed` and every pitch drops by the same factor (0.5:
    twice as long, one octave lower; the 219 Hz ring of a slip sounds at 110 Hz).

    Returns
    -------
    Path
        The file; by default ``OUTDIR-NAME_motion_N.wav`` (``..._x0.5.wav`` slowed) in the
        current folder (not in the output folder, which `vag process` replaces whole).
    MotionAudio
        Its samples and the motion's times.

    Raises
    ------
    VagError
        When the motion does not exist, the speed is out of range or the input session
        cannot be used (missing, or changed since processing).
    """
    from vag._atomic import write_bytes
    from vag.errors import ParameterError
    from vag.io import read_session
    from vag.report.outputs import read_process_outputs

    if not (math.isfinite(speed) and 0.05 <= speed <= 4):
        raise ParameterError(f"--speed must be between 0.05 and 4, is {speed!r}")
    outputs = read_process_outputs(out_dir)
    motions = outputs.motions_table
    rows = motions.rows(np.asarray(motions["motion"]) == motion) if len(motions) else motions
    if not len(rows):
        known = (f"1-{int(np.max(motions['motion']))}" if len(motions)
                 else "none (no goniometer)")
        raise ParameterError(f"{outputs.out_dir}: no motion {motion}; motions: {known}")
    session_path, why = find_input_session(outputs)
    if session_path is None:
        raise unusable(why or "no input session")
    with read_session(session_path) as session:
        audio = motion_audio(session, rows.row(0), detect=_detect_section(outputs.summary),
                             rate_hz=None, max_s=None)
    rate = max(1, round(audio.rate_hz * speed))
    if path is None:
        suffix = "" if speed == 1 else f"_x{speed:g}"
        path = Path(f"{outputs.out_dir.resolve().name}_motion_{motion}{suffix}.wav")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes(path, wav_bytes(audio.samples, rate))
    return path, audio


def _detect_section(summary: SessionSummary) -> Any:
    """The processing's ``[detect]`` section (summary.json's config), else the defaults."""
    from vag.config import Config, load_config

    try:
        return Config.model_validate(summary.config).detect
    except (TypeError, ValueError):
        return load_config().detect
