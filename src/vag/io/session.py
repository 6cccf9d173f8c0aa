"""The vag session file (docs/session_format.md): reading, lazily and in chunks.

A `Session` keeps the HDF5 file open read-only and hands out `Stream` objects whose
samples are read on demand, as physical values (raw x conversion + offset), in float64.
A two-hour recording is never loaded whole unless a caller asks for it.

Every deviation from the contract is a one-line `SessionFormatError` naming the file
and the item.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from vag.errors import CalibrationError, SessionFormatError

FORMAT_NAME = "vag-session"
#: The version this package writes for sessions with a goniometer (plain contract 1.0).
FORMAT_VERSION = "1.0"
#: Written for sessions without a goniometer: 1.1 makes /acquisition/goniometer optional.
FORMAT_VERSION_NO_GONIOMETER = "1.1"
SUPPORTED_MAJOR = 1

STREAM_UNITS = ("V", "Pa", "m/s^2", "deg", "a.u.")
SEX_VALUES = ("F", "M", "U")
KNEE_VALUES = ("left", "right")
#: Samples read at a time by `Stream.iter_chunks` unless asked otherwise (~8 MB of float64).
DEFAULT_CHUNK_SAMPLES = 1 << 20

# What vag reads and writes (docs/guarantees.md, "Bounded resources"). The contract asks
# only for a rate > 0, but rates and times size the filters, windows and loops of every
# later stage: a goniometer `rate` of 1e9 (a unit mistake) asked numpy for gigabytes. Every
# number that sizes work is checked here, before any stage sees it, so that the work and
# memory of `vag process` depend on the samples in the file, never on an attribute's value.
#: Lowest sampling rate, Hz: below it neither a knee motion nor a slip can be resolved.
MIN_RATE_HZ = 1.0
#: Highest sampling rate, Hz: VAG is recorded at 2-100 kHz, goniometers at 10 Hz-100 kHz.
MAX_RATE_HZ = 1e6
#: Largest magnitude of `conversion`, `offset` and of a physical sample value: squares and
#: sums of squares of such values (band power, RMS) stay finite in float64.
MAX_ABS_VALUE = 1e100
#: Largest magnitude of a calibration angle, deg (a knee angle is within +-180 deg).
MAX_CALIBRATION_DEG = 360.0
#: Calibration readings must spread over this fraction of their magnitude, or the line
#: through them is decided by rounding (0.2 V and 0.2 V + 1e-300 gave a slope of 9e301).
CALIBRATION_SPREAD_FRACTION = 1e-9
#: A sample's time (`starting_time` + i / rate) must be resolved in float64 to this fraction
#: of the sample step; a `starting_time` of 1e15 s resolves only 0.125 s.
TIME_RESOLUTION_FRACTION = 0.01


@dataclass(frozen=True)
class Subject:
    """Who was recorded."""

    subject_id: str
    age_years: float | None = None
    sex: str | None = None
    knee: str | None = None
    group: str | None = None


@dataclass(frozen=True)
class Calibration:
    """Goniometer reference points: reading (volts) against knee flexion angle (deg)."""

    volts: np.ndarray
    degrees: np.ndarray
    model: str = "linear"

    def __post_init__(self) -> None:
        object.__setattr__(self, "volts", np.asarray(self.volts, dtype=float).reshape(-1))
        object.__setattr__(self, "degrees", np.asarray(self.degrees, dtype=float).reshape(-1))

    def problem(self) -> str | None:
        """Why these points cannot define an angle, or None when they can."""
        v, d = self.volts, self.degrees
        if v.size != d.size:
            return f"volts has {v.size} points but degrees has {d.size}"
        if v.size < 2:
            return f"needs two or more points, has {v.size}"
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(d))):
            return "points are not all finite"
        if np.ptp(v) == 0:
            return "all volts readings are equal, so no line can be fitted"
        if np.ptp(d) == 0:
            return "all angles are equal, so no line can be fitted"
        if np.abs(v).max() > MAX_ABS_VALUE:
            return f"a volts reading is beyond the +-{MAX_ABS_VALUE:g} vag processes"
        if np.abs(d).max() > MAX_CALIBRATION_DEG:
            return f"an angle is beyond +-{MAX_CALIBRATION_DEG:g} deg"
        if np.ptp(v) < CALIBRATION_SPREAD_FRACTION * np.abs(v).max():
            return (f"the volts readings span only {np.ptp(v):.3g} V around "
                    f"{np.abs(v).max():.3g} V, too little to define a line")
        if self.model != "linear":
            return f"unknown model {self.model!r}; choose 'linear'"
        return None


@dataclass(frozen=True)
class StreamInfo:
    """Metadata of one acquisition stream (the contract's dataset attributes)."""

    rate: float
    unit: str
    conversion: float = 1.0
    offset: float = 0.0
    starting_time: float = 0.0
    device: str | None = None


def _within_bound(raw: np.ndarray, values: np.ndarray, conversion: float,
                  offset: float) -> bool:
    """Whether every physical value is finite and within +-`MAX_ABS_VALUE`.

    Stored integers map monotonically to their values (rounded products and sums keep
    order), so the smallest and largest stored sample hold the extreme values: two
    integer passes instead of a float one and a temporary. Anything else (floats, whose
    NaN the comparison catches as False) is checked sample by sample.
    """
    if raw.dtype.kind in "iu" and math.isfinite(conversion) and math.isfinite(offset):
        ends = values[[int(raw.argmin()), int(raw.argmax())]]
    else:
        ends = values
    return bool(np.abs(ends).max() <= MAX_ABS_VALUE)


def _exact(value: float) -> str:
    """`value` in the short ``g`` form unless that rounds it (1000000.0000001 is not 1e+06)."""
    short = f"{value:g}"
    return short if float(short) == value else repr(value)


def stream_number_problem(*, rate: float, conversion: float = 1.0, offset: float = 0.0,
                          starting_time: float = 0.0, n_samples: int = 0
                          ) -> tuple[str, str] | None:
    """The first of a stream's numbers that vag cannot work with, as (attribute, why).

    Parameters
    ----------
    rate : float
        Samples per second, Hz.
    conversion, offset : float
        Physical value = stored value x conversion + offset.
    starting_time : float
        Time of the first sample, s.
    n_samples : int
        Samples in the stream (for the time of the last sample).

    Returns
    -------
    tuple of (str, str) or None
        None when every number is within the bounds above.
    """
    numbers = {"rate": rate, "conversion": conversion, "offset": offset,
               "starting_time": starting_time}
    for key, value in numbers.items():
        if not math.isfinite(value):
            return key, f"must be finite, is {value}"
    if rate <= 0:
        return "rate", f"must be > 0, is {rate:g}"
    if rate > MAX_RATE_HZ:
        return "rate", (f"{_exact(rate)} Hz is above the {MAX_RATE_HZ:g} Hz vag processes "
                        "(a rate in Hz?)")
    if rate < MIN_RATE_HZ:
        return "rate", (f"{_exact(rate)} Hz is below the {MIN_RATE_HZ:g} Hz vag processes "
                        "(a rate in Hz?)")
    if conversion == 0:
        return "conversion", "must not be 0"
    for key in ("conversion", "offset"):
        if abs(numbers[key]) > MAX_ABS_VALUE:
            return key, (f"{numbers[key]:g} is beyond the +-{MAX_ABS_VALUE:g} vag processes "
                         "(physical values would overflow)")
    last = abs(starting_time) + n_samples / rate
    if float(np.spacing(last)) > TIME_RESOLUTION_FRACTION / rate:
        return "starting_time", (f"{starting_time:g} s is too large: float64 resolves times "
                                 f"there only to {float(np.spacing(last)):.3g} s, coarser than "
                                 f"the {1 / rate:.3g} s sample step allows")
    return None


def _attr_text(value: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, np.ndarray) and value.size == 1:
        return _attr_text(value.reshape(-1)[0])
    return str(value)


def _attr_float(value: Any) -> float:
    if isinstance(value, bytes | str):
        return float(value)
    arr = np.asarray(value)
    if arr.size != 1:
        raise ValueError(f"expected one number, got shape {arr.shape}")
    return float(arr.reshape(-1)[0])


class Stream:
    """One acquisition stream of a session, read lazily.

    Attributes
    ----------
    name : str
        ``"mic"`` or ``"goniometer"``.
    info : StreamInfo
        Rate (Hz), unit and the raw-to-physical conversion.
    n_samples : int
        Number of samples.
    """

    def __init__(self, dataset: h5py.Dataset, name: str, info: StreamInfo, path: Path) -> None:
        self._dataset = dataset
        self.name = name
        self.info = info
        self.path = path
        self.n_samples = int(dataset.shape[0])

    # Convenience views of the metadata -------------------------------------------------
    @property
    def rate(self) -> float:
        """Sampling rate in Hz."""
        return self.info.rate

    @property
    def unit(self) -> str:
        """Unit of the physical values."""
        return self.info.unit

    @property
    def starting_time(self) -> float:
        """Time of the first sample, s from the session start."""
        return self.info.starting_time

    @property
    def duration_s(self) -> float:
        """Length of the stream in seconds (n_samples / rate)."""
        return self.n_samples / self.info.rate

    @property
    def raw_dtype(self) -> np.dtype:
        """The stored sample type."""
        return self._dataset.dtype

    def __len__(self) -> int:
        return self.n_samples

    def __repr__(self) -> str:
        return (
            f"Stream({self.name!r}, n_samples={self.n_samples}, rate={self.rate:g} Hz, "
            f"unit={self.unit!r})"
        )

    # Reading ------------------------------------------------------------------------
    def read_raw(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Stored samples ``[start:stop]`` as they are in the file (no conversion)."""
        stop = self.n_samples if stop is None else min(int(stop), self.n_samples)
        start = max(0, int(start))
        if stop <= start:
            return np.empty(0, dtype=self._dataset.dtype)
        try:
            return self._dataset[start:stop]
        except (OSError, RuntimeError, ValueError) as exc:  # a damaged chunk
            raise SessionFormatError(
                f"/acquisition/{self.name}: cannot read samples {start}-{stop}: "
                f"{_reason(exc)}", path=self.path,
            ) from None

    def read(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Physical values ``[start:stop]`` (raw x conversion + offset), float64.

        Raises
        ------
        SessionFormatError
            When a sample in the range is NaN or infinite.
        """
        return self.physical(self.read_raw(start, stop), start=start)

    def physical(self, raw: np.ndarray, *, start: int = 0) -> np.ndarray:
        """Physical values (float64) of stored samples `raw` that begin at index `start`.

        For callers that need both the stored and the physical samples of a range
        without reading it twice.

        Raises
        ------
        SessionFormatError
            When a value is NaN or infinite (the index named counts from `start`).
        """
        raw = np.asarray(raw)
        conversion, offset = self.info.conversion, self.info.offset
        values = (raw.astype(np.float64) if conversion == 1.0 else  # one pass, same numbers
                  np.multiply(raw, conversion, dtype=np.float64))
        if offset != 0.0:
            values += offset
        if values.size and not _within_bound(raw, values, conversion, offset):
            bad_at = ~(np.abs(values) <= MAX_ABS_VALUE)
            first = int(np.flatnonzero(bad_at)[0])
            bad = first + max(0, int(start))
            what = ("non-finite sample" if not np.isfinite(values[first]) else
                    f"sample of {values[first]:g} {self.unit} (beyond the +-{MAX_ABS_VALUE:g} "
                    "vag processes: conversion or offset wrong?)")
            raise SessionFormatError(
                f"/acquisition/{self.name}: {what} at index {bad} "
                f"(t = {bad / self.rate:.6g} s)",
                path=self.path,
            )
        return values

    def iter_chunks(
        self, chunk_samples: int = DEFAULT_CHUNK_SAMPLES, *, overlap: int = 0
    ) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(start_index, values)`` pieces covering the stream in order.

        Each piece after the first begins `overlap` samples before the end of the previous
        one, so a filter can be run per piece with its edge effects cut away.
        """
        if chunk_samples <= overlap:
            raise ValueError("chunk_samples must exceed overlap")
        start = 0
        while start < self.n_samples:
            lo = max(0, start - overlap)
            stop = min(self.n_samples, start + chunk_samples)
            yield lo, self.read(lo, stop)
            start = stop

    def time(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Sample times in seconds from the session start, ``[start:stop]``."""
        stop = self.n_samples if stop is None else min(int(stop), self.n_samples)
        return self.info.starting_time + np.arange(start, stop) / self.info.rate

    def scan(self) -> StreamStats:
        """Read the whole stream once in chunks: range, and a check that all is finite."""
        lo, hi, total = math.inf, -math.inf, 0
        for _, values in self.iter_chunks():
            if values.size:
                lo = min(lo, float(values.min()))
                hi = max(hi, float(values.max()))
                total += values.size
        if total == 0:
            raise SessionFormatError(f"/acquisition/{self.name}: stream is empty", path=self.path)
        return StreamStats(minimum=lo, maximum=hi)


@dataclass(frozen=True)
class StreamStats:
    """Range of a stream's physical values."""

    minimum: float
    maximum: float


@dataclass
class Session:
    """An open session file. Use as a context manager, or call `close`.

    Attributes
    ----------
    path : Path
        The file.
    format_version : str
        The file's ``format_version``.
    subject : Subject
    mic : Stream
    goniometer : Stream or None
        None for a session recorded without an angle channel (format 1.1).
    calibration : Calibration or None
        The goniometer's reference points; None when the goniometer is already in degrees
        or absent.
    session_start_time : str or None
    """

    path: Path
    format_version: str
    subject: Subject
    mic: Stream
    goniometer: Stream | None
    calibration: Calibration | None
    session_start_time: str | None = None
    _file: h5py.File | None = field(default=None, repr=False)

    @property
    def has_goniometer(self) -> bool:
        """Whether the session has an angle channel."""
        return self.goniometer is not None

    @property
    def duration_s(self) -> float:
        """The span covered by the streams, s."""
        ends = [s.starting_time + s.duration_s for s in self.streams]
        starts = [s.starting_time for s in self.streams]
        return max(ends) - min(starts)

    @property
    def streams(self) -> list[Stream]:
        """The streams present (mic first)."""
        return [s for s in (self.mic, self.goniometer) if s is not None]

    def group(self, name: str) -> h5py.Group | None:
        """An extra group of the file (e.g. ``"truth"``), or None when absent."""
        assert self._file is not None, "session is closed"
        obj = self._file.get(name)
        return obj if isinstance(obj, h5py.Group) else None

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _reason(exc: BaseException) -> str:
    """The first line of an h5py error, without its long tail of HDF5 internals."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text[:200]


def _fail(path: Path, item: str, problem: str) -> SessionFormatError:
    return SessionFormatError(f"{item}: {problem}", path=path)


def _open_hdf5(path: Path) -> h5py.File:
    if not path.exists():
        raise SessionFormatError("no such file", path=path)
    if path.is_dir():
        raise SessionFormatError("is a directory, not a session file", path=path)
    if not os.access(path, os.R_OK):
        raise SessionFormatError("permission denied", path=path)
    try:
        if not h5py.is_hdf5(path):
            raise SessionFormatError("not an HDF5 file (is it a raw recording? try `vag import`)",
                                     path=path)
        return h5py.File(path, "r")
    except SessionFormatError:
        raise
    except (OSError, RuntimeError, ValueError) as exc:
        reason = str(exc).split("(")[0].strip() or type(exc).__name__
        raise SessionFormatError(f"truncated or corrupt HDF5 file ({reason})", path=path) from None


def _read_subject(f: h5py.File, path: Path) -> Subject:
    grp = f.get("subject")
    if not isinstance(grp, h5py.Group):
        raise _fail(path, "/subject", "missing required group")
    attrs = grp.attrs
    if "subject_id" not in attrs:
        raise _fail(path, "/subject attr subject_id", "missing required attribute")
    subject_id = _attr_text(attrs["subject_id"]).strip()
    if not subject_id:
        raise _fail(path, "/subject attr subject_id", "must be non-empty")
    age: float | None = None
    if "age_years" in attrs:
        try:
            age = _attr_float(attrs["age_years"])
        except (TypeError, ValueError):
            raise _fail(path, "/subject attr age_years", "is not a number") from None
        if math.isnan(age):
            age = None
        elif not 0 <= age <= 150:
            raise _fail(path, "/subject attr age_years", f"{age:g} is not an age in years")
    sex = _attr_text(attrs["sex"]) if "sex" in attrs else None
    if sex is not None and sex not in SEX_VALUES:
        raise _fail(path, "/subject attr sex", f"{sex!r} is not one of {', '.join(SEX_VALUES)}")
    knee = _attr_text(attrs["knee"]) if "knee" in attrs else None
    if knee is not None and knee not in KNEE_VALUES:
        raise _fail(path, "/subject attr knee", f"{knee!r} is not one of {', '.join(KNEE_VALUES)}")
    group = _attr_text(attrs["group"]) if "group" in attrs else None
    return Subject(subject_id=subject_id, age_years=age, sex=sex, knee=knee, group=group)


def _read_stream(f: h5py.File, name: str, path: Path) -> Stream:
    item = f"/acquisition/{name}"
    ds = f.get(f"acquisition/{name}")
    if not isinstance(ds, h5py.Dataset):
        raise _fail(path, item, "missing required dataset")
    if ds.ndim != 1:
        raise _fail(path, item, f"must be a 1-D dataset, has shape {ds.shape}")
    if ds.dtype.kind not in "iuf":
        raise _fail(path, item, f"samples must be int or float, not {ds.dtype}")
    if ds.shape[0] == 0:
        raise _fail(path, item, "stream is empty")
    attrs = ds.attrs
    if "rate" not in attrs:
        raise _fail(path, f"{item} attr rate", "missing required attribute")
    numbers: dict[str, float] = {}
    for key, default in (("rate", None), ("conversion", 1.0), ("offset", 0.0),
                         ("starting_time", 0.0)):
        if key not in attrs:
            numbers[key] = float(default)  # type: ignore[arg-type]
            continue
        try:
            numbers[key] = _attr_float(attrs[key])
        except (TypeError, ValueError):
            raise _fail(path, f"{item} attr {key}", "is not a number") from None
    problem = stream_number_problem(**numbers, n_samples=int(ds.shape[0]))
    if problem is not None:
        raise _fail(path, f"{item} attr {problem[0]}", problem[1])
    if "unit" not in attrs:
        raise _fail(path, f"{item} attr unit", "missing required attribute")
    unit = _attr_text(attrs["unit"])
    if unit not in STREAM_UNITS:
        raise _fail(path, f"{item} attr unit", f"{unit!r} is not one of {', '.join(STREAM_UNITS)}")
    device = _attr_text(attrs["device"]) if "device" in attrs else None
    info = StreamInfo(rate=numbers["rate"], unit=unit, conversion=numbers["conversion"],
                      offset=numbers["offset"], starting_time=numbers["starting_time"],
                      device=device)
    return Stream(ds, name, info, path)


def _read_calibration(f: h5py.File, path: Path, goniometer: Stream) -> Calibration | None:
    grp = f.get("calibration/goniometer")
    if goniometer.unit == "deg":
        return None  # already calibrated; any points present are informational
    if goniometer.unit != "V":
        raise _fail(path, "/acquisition/goniometer attr unit",
                    f"{goniometer.unit!r} cannot be turned into an angle; use 'V' or 'deg'")
    if not isinstance(grp, h5py.Group):
        raise _fail(path, "/calibration/goniometer", "missing (required when the goniometer unit "
                    "is 'V')")
    arrays = {}
    for key in ("volts", "degrees"):
        ds = grp.get(key)
        if not isinstance(ds, h5py.Dataset):
            raise _fail(path, f"/calibration/goniometer/{key}", "missing required dataset")
        if ds.ndim != 1:
            raise _fail(path, f"/calibration/goniometer/{key}",
                        f"must be a 1-D dataset, has shape {ds.shape}")
        if ds.dtype.kind not in "iuf":
            raise _fail(path, f"/calibration/goniometer/{key}", f"must be numeric, not {ds.dtype}")
        arrays[key] = ds[()]
    model = _attr_text(grp.attrs["model"]) if "model" in grp.attrs else "linear"
    cal = Calibration(volts=arrays["volts"], degrees=arrays["degrees"], model=model)
    problem = cal.problem()
    if problem:
        raise CalibrationError(f"/calibration/goniometer: {problem}", path=path)
    return cal


def read_session(path: str | os.PathLike[str]) -> Session:
    """Open a session file read-only and check its structure against the contract.

    Sample values are checked as they are read (`Stream.read` refuses NaN and inf);
    `validate_session` reads everything once to check it all up front.

    Parameters
    ----------
    path : str or Path
        The ``.h5`` session file.

    Returns
    -------
    Session
        Open on the file; close it (or use ``with``) when done.

    Raises
    ------
    SessionFormatError
        For anything that breaks the contract, naming the file and the item.
    """
    path = Path(path)
    f = _open_hdf5(path)
    try:
        root = f.attrs
        if "format" not in root:
            raise _fail(path, "/ attr format", "missing required attribute (not a vag session)")
        fmt = _attr_text(root["format"])
        if fmt != FORMAT_NAME:
            raise _fail(path, "/ attr format", f"is {fmt!r}, expected {FORMAT_NAME!r}")
        if "format_version" not in root:
            raise _fail(path, "/ attr format_version", "missing required attribute")
        version = _attr_text(root["format_version"])
        try:
            major = int(version.split(".")[0])
        except ValueError:
            raise _fail(path, "/ attr format_version", f"{version!r} is not a version") from None
        if major != SUPPORTED_MAJOR:
            raise _fail(path, "/ attr format_version",
                        f"major version {major} is not supported (this vag reads "
                        f"{SUPPORTED_MAJOR}.x)")
        start_time = _attr_text(root["session_start_time"]) if "session_start_time" in root \
            else None
        subject = _read_subject(f, path)
        if not isinstance(f.get("acquisition"), h5py.Group):
            raise _fail(path, "/acquisition", "missing required group")
        mic = _read_stream(f, "mic", path)
        has_gonio = "goniometer" in f["acquisition"]
        if not has_gonio and version == FORMAT_VERSION:
            raise _fail(path, "/acquisition/goniometer",
                        "missing required dataset (format 1.0 requires it; sessions without a "
                        "goniometer are format 1.1)")
        goniometer = _read_stream(f, "goniometer", path) if has_gonio else None
        calibration = _read_calibration(f, path, goniometer) if goniometer else None
    except SessionFormatError:
        f.close()
        raise
    except (OSError, RuntimeError, KeyError, ValueError, TypeError) as exc:
        # h5py raises these for damaged metadata (a flipped byte in an object header)
        f.close()
        raise SessionFormatError(f"corrupt HDF5 file ({_reason(exc)})", path=path) from None
    except BaseException:
        f.close()
        raise
    return Session(path=path, format_version=version, subject=subject, mic=mic,
                   goniometer=goniometer, calibration=calibration,
                   session_start_time=start_time, _file=f)


def validate_session(path: str | os.PathLike[str]) -> dict[str, StreamStats]:
    """Check a session file completely, samples included; return each stream's range."""
    with read_session(path) as session:
        return {s.name: s.scan() for s in session.streams}
