"""Small hand-built session files with known motions and slip times (fast, for the
orchestrator, output and CLI tests; the accuracy tests use vag.simulate)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vag.io import Calibration, StreamData, StreamInfo, Subject, write_session
from vag.model import ModelParams, simulate_exact

F_N = 219.0  # Hz, the contact's natural frequency
XI = 0.27


def stick_slip(params: ModelParams, fs: float, duration_s: float,
               runs: list[tuple[float, float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration (m/s^2) of the exact solver's runs ``(t0, t1, velocity_mm_s)`` sampled
    at `fs` over `duration_s`, and their break-away times (s)."""
    n = round(duration_s * fs)
    t = np.arange(n) / fs
    x = np.zeros(n)
    truth = []
    for t0, t1, v in runs:
        sol = simulate_exact(params, velocity_m_s=v * 1e-3, duration_s=t1 - t0, t0_s=t0)
        inside = (t >= t0) & (t <= t1)
        x[inside] += sol.sample(t[inside])[2]
        truth.append(np.asarray(sol.breakaway_times_s))
    return x, np.concatenate(truth) if truth else np.empty(0)


def slip_transients(t: np.ndarray, times: np.ndarray, amplitude: float) -> np.ndarray:
    """Sum of damped 219 Hz oscillations starting at `times` (s), sampled at `t`."""
    out = np.zeros(t.size)
    fs = 1.0 / (t[1] - t[0])
    wn = 2 * np.pi * F_N
    n = int(6 / (XI * wn) * fs)
    tau = np.arange(n) / fs
    shape = amplitude * np.exp(-XI * wn * tau) * np.sin(wn * np.sqrt(1 - XI**2) * tau)
    for s in times:
        i = round((s - t[0]) * fs)
        if 0 <= i < t.size:
            m = min(n, t.size - i)
            out[i:i + m] += shape[:m]
    return out


def make_session(
    path: Path,
    *,
    speeds: tuple[float, ...] = (5.0, 20.0, 4.0, 20.0),
    mic_rate_hz: float = 8000.0,
    gonio_rate_hz: float = 1000.0,
    slip_period_s: float = 0.012,
    stick_slip_below_deg_s: float = 9.5,
    noise: float = 0.002,
    amplitude: float = 0.05,
    goniometer: bool = True,
    gonio_start_s: float = 0.0,
    seed: int = 0,
) -> dict:
    """A session of alternating up / down motions (90 <-> 10 deg) at `speeds` (deg/s).

    Motions slower than `stick_slip_below_deg_s` carry slips every `slip_period_s`.
    Returns the truth: motion start/end times, directions, speeds, slip times.
    """
    rng = np.random.default_rng(seed)
    pause = 1.0
    t_grid, angle_grid = [0.0], [90.0]
    truth = {"start": [], "end": [], "direction": [], "speed": [], "slips": []}
    t, a = pause, 90.0
    t_grid.append(t)
    angle_grid.append(a)
    for k, v in enumerate(speeds):
        target = 10.0 if k % 2 == 0 else 90.0
        dur = abs(target - a) / v
        truth["start"].append(t)
        truth["end"].append(t + dur)
        truth["direction"].append("up" if target < a else "down")
        truth["speed"].append(v)
        if v < stick_slip_below_deg_s:
            truth["slips"].extend(np.arange(t + 0.05, t + dur - 0.05, slip_period_s))
        t, a = t + dur, target
        t_grid.append(t)
        angle_grid.append(a)
        t += pause
        t_grid.append(t)
        angle_grid.append(a)
    duration = t
    tg = gonio_start_s + np.arange(int((duration - gonio_start_s) * gonio_rate_hz)) / gonio_rate_hz
    angle = np.interp(tg, t_grid, angle_grid)
    volts_per_deg = 0.04
    tm = np.arange(int(duration * mic_rate_hz)) / mic_rate_hz
    slips = np.array(truth["slips"])
    mic = noise * rng.normal(size=tm.size) + slip_transients(tm, slips, amplitude)
    gonio = None
    cal = None
    if goniometer:
        reading = 0.2 + volts_per_deg * angle + 0.0005 * rng.normal(size=tg.size)
        gonio = StreamData(reading.astype(np.float32),
                           StreamInfo(rate=gonio_rate_hz, unit="V", starting_time=gonio_start_s))
        cal = Calibration(volts=0.2 + volts_per_deg * np.array([0.0, 45.0, 90.0]),
                          degrees=[0.0, 45.0, 90.0])
    write_session(path, subject=Subject("T01", age_years=42.0, sex="F", knee="left",
                                        group="test"),
                  mic=StreamData(mic.astype(np.float32), StreamInfo(rate=mic_rate_hz, unit="V")),
                  goniometer=gonio, calibration=cal)
    truth["slips"] = slips
    return truth
