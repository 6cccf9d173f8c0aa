"""Slip-event detection on signals built from the model: accuracy, robustness, errors.

The microphone signal is the patella's acceleration from the exact stick-slip solver
(`vag.model.simulate_exact`), plus white noise, mains hum and isolated clicks, times a
rig gain. Truth is the solver's break-away times.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from vag.config import load_config
from vag.errors import ParameterError
from vag.model import ModelParams
from vag.pipeline.detect import (
    DETECTORS,
    PARAM_KEYS,
    SlipEvents,
    detect_slips,
    detection_params,
    methods_text,
)

_spec = importlib.util.spec_from_file_location("pipeline_sessions",
                                               Path(__file__).with_name("_sessions.py"))
sessions = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sessions)

METHODS = sorted(DETECTORS)
PARAMS = ModelParams.from_config(load_config().model)
#: Break-away acceleration step of the default model, N (mu_s - mu_d) / m, m/s^2.
STEP = 250 * 0.005 / 0.040


def stick_slip(fs: float, duration_s: float, runs: list[tuple[float, float, float]],
               ) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration (m/s^2) and break-away times (s) of runs ``(t0, t1, velocity_mm_s)``."""
    return sessions.stick_slip(PARAMS, fs, duration_s, runs)


def hum(fs: float, n: int, amplitude: float) -> np.ndarray:
    t = np.arange(n) / fs
    return amplitude * sum(a * np.sin(2 * np.pi * 50 * k * t + k)
                           for k, a in enumerate([1.0, 0.4, 0.2, 0.1], start=1))


def clicks(fs: float, n: int, times_s: np.ndarray, amplitude: float) -> np.ndarray:
    """Isolated impacts: a 1.2 kHz ring-down (1.5 ms) at each time."""
    x = np.zeros(n)
    k = np.arange(round(0.006 * fs)) / fs
    shape = amplitude * np.exp(-k / 0.0015) * np.sin(2 * np.pi * 1200 * k)
    for ts in times_s:
        i = round(ts * fs)
        seg = shape[:max(0, n - i)]
        x[i:i + seg.size] += seg
    return x


def match(found: np.ndarray, truth: np.ndarray, tol_s: float = 0.002) -> tuple[float, float]:
    """(recall, precision) of event times within `tol_s`."""
    if found.size == 0 or truth.size == 0:
        return (0.0 if truth.size else 1.0), (0.0 if found.size else 1.0)
    d_truth = np.abs(truth[:, None] - found[None, :]).min(axis=1)
    d_found = np.abs(found[:, None] - truth[None, :]).min(axis=1)
    return float(np.mean(d_truth <= tol_s)), float(np.mean(d_found <= tol_s))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(42)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("fs", [8000.0, 20000.0, 50000.0, 100000.0])
def test_recovers_breakaways_at_every_rate(method, fs, rng):
    x, truth = stick_slip(fs, 2.0, [(0.3, 1.7, 5.0)])
    x = x + 0.05 * STEP * rng.standard_normal(x.size)
    ev = detect_slips(x, fs, method=method)
    recall, precision = match(ev.times_s[ev.in_burst], truth)
    assert recall >= 0.99 and precision >= 0.99
    assert ev.n_bursts == 1
    assert abs(int(ev.bursts.n_events[0]) - truth.size) <= 2
    # onsets within a fraction of a ms of the break-aways
    err = ev.times_s[ev.in_burst][:, None] - truth[None, :]
    nearest = err[np.arange(err.shape[0]), np.abs(err).argmin(axis=1)]
    assert np.median(np.abs(nearest)) < 0.5e-3


@pytest.mark.parametrize("method", METHODS)
def test_slow_and_fast_stick_slip_counted(method, rng):
    fs = 20000.0
    x, truth = stick_slip(fs, 8.0, [(0.5, 3.5, 1.0), (4.5, 7.5, 5.8)])  # 1.0 mm/s: ~45 ms
    x = x + 0.05 * STEP * rng.standard_normal(x.size)
    ev = detect_slips(x, fs, method=method, max_event_gap_ms=120.0)
    assert ev.n_bursts == 2
    for k, (t0, t1) in enumerate([(0.5, 3.5), (4.5, 7.5)]):
        n_true = int(np.sum((truth >= t0) & (truth <= t1)))
        assert abs(int(ev.bursts.n_events[k]) - n_true) <= max(1, 0.01 * n_true)


def test_gain_does_not_matter(rng):
    fs = 20000.0
    x, _ = stick_slip(fs, 3.0, [(0.5, 2.5, 4.0)])
    x = x + 0.05 * STEP * rng.standard_normal(x.size) + hum(fs, x.size, 0.1 * STEP)
    ref = detect_slips(x, fs)
    for gain in (1e-4, 1e-2, 100.0):
        ev = detect_slips(gain * x, fs)
        np.testing.assert_array_equal(ev.sample_indices, ref.sample_indices)
        np.testing.assert_allclose(ev.amplitudes, gain * ref.amplitudes, rtol=1e-5)  # float32


def test_slow_gain_drift_changes_nothing(rng):
    fs = 20000.0
    x, truth = stick_slip(fs, 20.0, [(2.0, 5.0, 3.0), (9.0, 12.0, 4.0), (15.0, 18.0, 5.0)])
    x = x + 0.05 * STEP * rng.standard_normal(x.size)
    drift = 1.0 + 0.3 * np.sin(2 * np.pi * np.arange(x.size) / fs / 40.0)  # +-30 %, 40 s
    ev = detect_slips(x * drift, fs)
    recall, precision = match(ev.times_s[ev.in_burst], truth)
    assert recall >= 0.99 and precision >= 0.99
    assert ev.n_bursts == 3


@pytest.mark.parametrize("method", METHODS)
def test_hum_noise_and_clicks_make_no_burst(method, rng):
    fs = 20000.0
    n = round(30 * fs)
    t_clicks = 0.5 + 0.6 * np.arange(45) + rng.uniform(0, 0.3, 45)  # >= 0.3 s apart
    x = (0.05 * STEP * rng.standard_normal(n) + hum(fs, n, 0.5 * STEP)
         + clicks(fs, n, t_clicks, 1.5 * STEP))
    ev = detect_slips(x, fs, method=method)
    assert ev.n_bursts == 0
    assert np.all(ev.burst_ids == -1)
    if method == "envelope":  # the clicks themselves are found, as isolated events
        recall, _ = match(ev.times_s, t_clicks, tol_s=0.003)
        assert recall >= 0.95
    else:  # a 1.2 kHz click hardly correlates with the 219 Hz slip template
        assert ev.n_events <= t_clicks.size


@pytest.mark.parametrize("method", METHODS)
def test_stick_slip_under_strong_hum(method, rng):
    """Hum RMS 2.5 dB below the stick-slip RMS (the simulator default is -10 dB)."""
    fs = 20000.0
    x, truth = stick_slip(fs, 4.0, [(0.5, 3.5, 5.0)])
    x = x + 0.05 * STEP * rng.standard_normal(x.size) + hum(fs, x.size, 0.3 * STEP)
    ev = detect_slips(x, fs, method=method)
    recall, precision = match(ev.times_s[ev.in_burst], truth)
    assert recall >= 0.98 and precision >= 0.98


def test_steady_sliding_has_no_burst(rng):
    fs = 20000.0
    x, truth = stick_slip(fs, 3.0, [(0.5, 2.5, 8.7)])  # above the critical 5.844 mm/s
    assert truth.size < 5
    x = x + 0.05 * STEP * rng.standard_normal(x.size)
    ev = detect_slips(x, fs)
    assert ev.n_bursts == 0


def test_low_rate_clamps_band_with_warning(rng):
    fs = 2000.0
    x, truth = stick_slip(fs, 3.0, [(0.5, 2.5, 4.0)])
    x = x + 0.05 * STEP * rng.standard_normal(x.size)
    ev = detect_slips(x, fs)
    assert ev.params["band_high_hz"] == pytest.approx(900.0)
    assert len(ev.warnings) == 1 and "clamped to 100-900 Hz" in ev.warnings[0]
    recall, precision = match(ev.times_s[ev.in_burst], truth)
    assert recall >= 0.97 and precision >= 0.97
    assert detect_slips(x[:4000], 8000.0).warnings == ()


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("kind", ["empty", "silent", "constant", "tiny"])
def test_degenerate_input_gives_no_events(method, kind):
    fs = 20000.0
    x = {"empty": np.zeros(0), "silent": np.zeros(40000), "constant": np.full(40000, 3.7),
         "tiny": np.zeros(3)}[kind]
    ev = detect_slips(x, fs, method=method)
    assert isinstance(ev, SlipEvents)
    assert ev.n_events == 0 and ev.n_bursts == 0
    assert ev.times_s.shape == ev.amplitudes.shape == ev.burst_ids.shape == (0,)
    assert ev.bursts.start_s.shape == (0,)


def test_event_fields_and_starting_time(rng):
    fs = 20000.0
    x, _ = stick_slip(fs, 2.0, [(0.5, 1.5, 5.0)])
    x = x + 0.05 * STEP * rng.standard_normal(x.size)
    ev = detect_slips(x, fs)
    later = detect_slips(x, fs, starting_time_s=12.5)
    np.testing.assert_allclose(later.times_s, ev.times_s + 12.5)
    np.testing.assert_allclose(ev.times_s, ev.sample_indices / fs)
    assert np.all(np.diff(ev.times_s) > 0)
    assert ev.method == "envelope" and ev.sampling_rate == fs
    # amplitude ~ the break-away step (the band-pass passes the 211 Hz ring)
    assert 0.5 * STEP < np.median(ev.amplitudes) < 1.5 * STEP
    assert np.all(ev.amplitudes / ev.noise_levels > 8)
    b = ev.bursts
    assert b.start_s[0] == ev.times_s[ev.burst_ids == 0][0]
    assert b.end_s[0] == ev.times_s[ev.burst_ids == 0][-1]
    assert "SlipEvents(method='envelope'" in repr(ev)


def test_config_section_feeds_detect_slips():
    params = detection_params(load_config().detect)
    assert set(params) == set(PARAM_KEYS)
    ev = detect_slips(np.zeros(1000), 8000.0, **params)
    assert ev.params["threshold_sigma"] == load_config().detect.threshold_sigma


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"method": "wavelet"}, r"invalid detection method 'wavelet'; choose one of 'envelope', "
                            r"'matched'"),
    ({"threshold": 3}, r"unknown detection parameter 'threshold'; known: band_low_hz"),
    # the values are checked by the [detect] section's own rules (vag.config.DetectSection)
    ({"threshold_sigma": -1.0}, r"key detect\.threshold_sigma = -1\.0: Input should be "
                                r"greater than 0"),
    ({"min_burst_events": 2.5}, r"key detect\.min_burst_events = 2\.5: Input should be a valid "
                                r"integer, got a number with a fractional part"),
    ({"min_burst_events": 1}, r"key detect\.min_burst_events = 1: Input should be greater than "
                              r"or equal to 2"),
    ({"band_low_hz": 500.0, "band_high_hz": 400.0}, r"\[detect\]: band_low_hz \(500 Hz\) must be "
                                                     r"below band_high_hz \(400 Hz\)"),
    ({"noise_quantile": 1.5}, r"key detect\.noise_quantile = 1\.5: Input should be less than 1"),
    ({"template_damping_ratio": 1.2}, r"key detect\.template_damping_ratio = 1\.2: Input should "
                                      r"be less than 1"),
    ({"filter_order": True}, r"\[detect\]: filter_order must be a number, not True"),
])
def test_parameter_errors(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        detect_slips(np.zeros(100), 8000.0, **kwargs)


def test_signal_and_rate_errors():
    with pytest.raises(ParameterError, match=r"mic must be a 1-D array, got shape \(2, 5\)"):
        detect_slips(np.zeros((2, 5)), 8000.0)
    x = np.zeros(10)
    x[7] = np.nan
    with pytest.raises(ParameterError, match="mic has a non-finite sample at index 7"):
        detect_slips(x, 8000.0)
    with pytest.raises(ParameterError, match="sampling_rate must be a positive number of Hz, "
                                             "not 0"):
        detect_slips(np.zeros(10), 0)
    with pytest.raises(ParameterError, match="sampling rate 200 Hz leaves no detection band "
                                             "above band_low_hz = 100 Hz"):
        detect_slips(np.zeros(10), 200.0)


def test_digital_silence_is_not_the_noise_floor(rng):
    """Zero-filled stretches (a recorder not yet running) must not pull the noise level to
    zero, which would make every noise peak an event."""
    fs = 8000.0
    x, truth = stick_slip(fs, 12.0, [(7.0, 10.0, 5.0)])
    x = x + 0.05 * STEP * rng.standard_normal(x.size)
    x[:round(5.0 * fs)] = 0.0
    ev = detect_slips(x, fs)
    recall, precision = match(ev.times_s, truth)
    assert recall >= 0.99 and precision >= 0.99
    assert ev.n_bursts == 1


def test_burst_longer_than_the_noise_window(rng):
    """A 60 s motion at 1 deg/s is stick-slip throughout: the whole-recording floor keeps
    the threshold where the quiet seconds around it put it."""
    fs = 8000.0
    x, truth = stick_slip(fs, 44.0, [(1.0, 43.0, 2.0)])
    x = x + 0.05 * STEP * rng.standard_normal(x.size)
    ev = detect_slips(x, fs, noise_window_s=10.0)
    recall, precision = match(ev.times_s[ev.in_burst], truth)
    assert recall >= 0.99 and precision >= 0.99


@pytest.mark.parametrize("method", METHODS)
def test_methods_text(method, rng):
    x, _ = stick_slip(20000.0, 2.0, [(0.5, 1.5, 5.0)])
    ev = detect_slips(x + 0.05 * STEP * rng.standard_normal(x.size), 20000.0, method=method)
    text = methods_text(ev)
    assert "band-pass of order 4 (100-3000 Hz)" in text
    assert f"{ev.n_events} events, {int(ev.in_burst.sum())} of them in 1 bursts" in text
    assert ("Hilbert envelope" in text) == (method == "envelope")
