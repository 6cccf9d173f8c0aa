"""`Stream.physical`: stored samples x conversion + offset in float64, checked against
`MAX_ABS_VALUE`; integers are checked by their extremes, which must say what every
sample says."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from vag.errors import SessionFormatError
from vag.io import StreamInfo
from vag.io.session import MAX_ABS_VALUE, Stream, _within_bound


def _old(raw: np.ndarray, conversion: float, offset: float) -> np.ndarray:
    values = raw.astype(np.float64)  # the formulation before: three passes
    if conversion != 1.0:
        values *= conversion
    if offset != 0.0:
        values += offset
    return values


@pytest.mark.parametrize("dtype", [np.int8, np.int16, np.uint16, np.int32, np.int64, np.uint64,
                                   np.float32, np.float64])
@pytest.mark.parametrize(("conversion", "offset"), [
    (1.0, 0.0), (3.0517578125e-05, 0.0), (-2.5e-3, 1.5), (1e96, -3.0), (-1e97, 0.0),
    (1e-300, 1e-300), (7.0, 1e100), (-1e100, -1e100), (1.0, 1e100)])
def test_values_and_bound_as_sample_by_sample(dtype, conversion, offset):
    rng = np.random.default_rng(7)
    if np.dtype(dtype).kind == "f":
        raw = (rng.standard_normal(3000) * 1e4).astype(dtype)
    else:
        info = np.iinfo(dtype)
        raw = rng.integers(info.min, info.max, size=3000, endpoint=True, dtype=dtype)
        raw[[17, 2500]] = info.max, info.min  # the extremes themselves
    stream = Stream(raw, "mic", StreamInfo(20000.0, "V", conversion=conversion, offset=offset),
                    Path("s.h5"))
    old = _old(raw, conversion, offset)
    ok = bool(np.abs(old).max() <= MAX_ABS_VALUE)
    assert _within_bound(raw, old, conversion, offset) == ok
    if ok:
        got = stream.physical(raw)
        assert got.dtype == np.float64 and np.array_equal(got, old)
    else:
        first = int(np.flatnonzero(~(np.abs(old) <= MAX_ABS_VALUE))[0])
        with pytest.raises(SessionFormatError, match=re.escape(f"at index {first + 10} ")):
            stream.physical(raw, start=10)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 2e100])
def test_floats_are_checked_sample_by_sample(bad):
    raw = np.zeros(100, np.float64)
    raw[42] = bad
    assert not _within_bound(raw, raw, 1.0, 0.0)
