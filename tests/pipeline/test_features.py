"""Features stage: VMS, R4, band powers, RMS, spectral centroid (Bączkowicz & Majorczyk 2014)."""

import numpy as np
import pytest
from scipy import signal

from vag.config import section
from vag.errors import ParameterError
from vag.pipeline.features import FEATURE_NAMES, MotionFeatures, feature_names

FS = 20_000.0
DEFAULT = section("features")


def motion_features(x, fs, *, settings=DEFAULT):
    """The features of one window, with the accumulator the features stage runs per motion."""
    acc = MotionFeatures(fs, np.asarray(x).size, settings)
    acc.push(x)
    return acc.result()


def test_sine_features():
    t = np.arange(int(2 * FS)) / FS
    x = 3.0 * np.sin(2 * np.pi * 150.0 * t) + 0.5
    f = motion_features(x, FS)
    assert f["rms"] == pytest.approx(3 / np.sqrt(2), rel=1e-4)
    assert f["r4"] == pytest.approx(6.0, rel=1e-4)
    assert f["power_50_250_hz"] == pytest.approx(4.5, rel=0.01)  # all of A^2 / 2
    assert f["power_250_450_hz"] < 1e-3 * f["power_50_250_hz"]
    assert f["spectral_centroid_hz"] == pytest.approx(150.0, rel=0.03)
    # 5 ms windows on a 150 Hz sine: MS varies a little from window to window
    assert 0 < f["vms"] < 0.2 * 4.5


def test_matches_scipy_welch_on_noise():
    x = np.random.default_rng(1).normal(size=int(3 * FS))
    f = motion_features(x, FS)
    freqs, psd = signal.welch(x, FS, nperseg=2000)
    for name, (lo, hi) in (("power_50_250_hz", (50, 250)), ("power_250_450_hz", (250, 450))):
        band = (freqs >= lo) & (freqs < hi)
        assert f[name] == pytest.approx(psd[band].sum() * 10.0, rel=1e-9)
    assert f["spectral_centroid_hz"] == pytest.approx(FS / 4, rel=0.01)  # white noise
    ms = (x[: x.size // 100 * 100].reshape(-1, 100) - x.mean()) ** 2
    assert f["vms"] == pytest.approx(ms.mean(axis=1).std(), rel=1e-9)


def test_vms_rises_with_bursts():
    rng = np.random.default_rng(2)
    steady = rng.normal(size=int(FS))
    bursty = steady * np.where(np.arange(steady.size) % 2000 < 200, 3.0, 0.5)
    assert motion_features(bursty, FS)["vms"] > 3 * motion_features(steady, FS)["vms"]


def test_chunked_equals_whole():
    x = np.random.default_rng(3).normal(size=123_457)
    whole = motion_features(x, FS)
    acc = MotionFeatures(FS, x.size, DEFAULT)
    for piece in np.split(x, [1, 999, 1000, 50_000, 99_999]):
        acc.push(piece)
    parts = acc.result()
    for name in FEATURE_NAMES:
        assert parts[name] == pytest.approx(whole[name], rel=1e-10), name


def test_windows_sharing_buffers_equal_their_own():
    """The windows of a stream share the tapered segments' buffer (`Workspace`): pushed in
    turn, each gives bit for bit what it gives alone."""
    from vag.pipeline.detectors._engine import Workspace

    rng = np.random.default_rng(5)
    xs = [rng.normal(size=n) * s for n, s in ((300_000, 1.0), (61_234, 3.0), (1_500, 0.2))]
    work = Workspace()
    shared = [MotionFeatures(FS, x.size, DEFAULT, work=work) for x in xs]
    for lo in range(0, 300_000, 70_000):
        for acc, x in zip(shared, xs, strict=True):
            acc.push(x[lo:lo + 70_000])
    for acc, x in zip(shared, xs, strict=True):
        alone = MotionFeatures(FS, x.size, DEFAULT)
        for lo in range(0, x.size, 70_000):
            alone.push(x[lo:lo + 70_000])
        assert acc.result() == alone.result()


@pytest.mark.parametrize("x", [np.zeros(0), np.zeros(4000), np.full(4000, 2.0)])
def test_empty_silent_constant(x):
    f = motion_features(x, FS)
    assert set(f) == set(FEATURE_NAMES)
    if x.size == 0:
        assert all(np.isnan(v) for v in f.values())
    else:
        assert all(f[k] == pytest.approx(0.0, abs=1e-12) for k in FEATURE_NAMES[:-1])
        assert np.isnan(f["spectral_centroid_hz"])


def test_short_window_and_low_rate():
    f = motion_features(np.random.default_rng(4).normal(size=50), FS)  # < one Welch segment
    assert np.isfinite(f["power_50_250_hz"]) and np.isfinite(f["rms"])
    low = motion_features(np.random.default_rng(5).normal(size=2000), 800.0)
    assert np.isnan(low["power_250_450_hz"])  # above the Nyquist frequency of 400 Hz
    assert np.isfinite(low["power_50_250_hz"])


def test_errors():
    with pytest.raises(ParameterError,
                       match=r"sampling_rate must be a positive number of Hz, not 0\.0"):
        motion_features(np.zeros(10), 0.0)


def test_band_power_columns_are_named_after_their_bands():
    settings = section("features", low_band_hz=(20.0, 100.0), high_band_hz=(100.0, 262.5))
    assert feature_names(settings) == ("vms", "r4", "power_20_100_hz", "power_100_262.5_hz",
                                       "rms", "spectral_centroid_hz")
    assert feature_names(DEFAULT) == FEATURE_NAMES == (
        "vms", "r4", "power_50_250_hz", "power_250_450_hz", "rms", "spectral_centroid_hz")
    t = np.arange(int(2 * FS)) / FS
    f = motion_features(3.0 * np.sin(2 * np.pi * 60.0 * t), FS, settings=settings)
    assert set(f) == set(feature_names(settings))
    assert f["power_20_100_hz"] == pytest.approx(4.5, rel=0.01)
    for low, high, message in [((300.0, 100.0), (250.0, 450.0), "low_band_hz must be"),
                               ((-5.0, 100.0), (250.0, 450.0), "low_band_hz must be"),
                               ((50.0, 250.0), (50.0, 250.0), "the same band")]:
        with pytest.raises(ParameterError, match=message):
            section("features", low_band_hz=low, high_band_hz=high)


def test_a_session_with_other_bands_gets_their_columns_and_a_nyquist_warning(tmp_path):
    import importlib.util
    from pathlib import Path

    from vag.config import load_config
    from vag.pipeline import process_session

    spec = importlib.util.spec_from_file_location(
        "feature_sessions", Path(__file__).parent / "_sessions.py")
    sessions = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sessions)
    path = tmp_path / "s.h5"
    sessions.make_session(path, speeds=(5.0, 20.0))
    config = load_config(overrides=["features.low_band_hz=[20, 100]",
                                    "features.high_band_hz=[100, 1e6]"])
    result = process_session(path, config=config)
    columns = list(result.motions.columns)
    assert "power_20_100_hz" in columns and "power_100_1e+06_hz" in columns
    assert "power_50_250_hz" not in columns
    assert result.motions["power_100_1e+06_hz"].isna().all()
    assert result.motions["power_20_100_hz"].notna().all()
    assert any("reaches above the mic's Nyquist frequency" in w
               for w in result.summary["warnings"])
