"""Benchmark of the slip detector: time per second of 20 kHz signal, against the floor.

The floor is one zero-phase band-pass pass (``scipy.signal.sosfiltfilt`` of the detector's
own Butterworth band) over the same samples, the least any zero-phase detector must do.
Measured, all in one run, in interleaved rounds (CPU time): `detect_slips` on 60 s in
memory for each method, and `detect_stream` on the same 60 s read from a freshly opened
session file in 30 s chunks, against opening, reading and filtering that file. Target
(issue 5): the whole pipeline within 3x of its floor; the detector is most of the
pipeline, so its own ratio should stay well under 3. The ``matched`` method within 3x of
the floor too (issue 16).

With ``--baseline SRC`` (another tree's ``src``, e.g. ``git archive`` of the commit before
a change), a second process runs the same rounds importing vag from there
(``PYTHONPATH=SRC``), one of its rounds after each of this tree's; each tree's ratios are
to its own process's floor, and "this tree / baseline" is the median of the per-round
quotients of the two detectors' CPU times.

Usage: ``python benchmarks/bench_detect.py [--quick] [--rounds N] [--baseline SRC]`` (7
rounds; ``--quick``: 20 s of signal, 3 rounds).
"""

from __future__ import annotations

import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy import signal

from vag.config import load_config
from vag.io import StreamData, StreamInfo, Subject, read_session, write_session
from vag.pipeline.detect import DETECTORS, detect_slips, detect_stream, detection_params

FS = 20_000.0
TARGET_RATIO = 3.0


def bench_signal(duration_s: float, seed: int = 0) -> np.ndarray:
    """Noise with stick-slip runs (every 9 ms) during half the time."""
    rng = np.random.default_rng(seed)
    n = round(duration_s * FS)
    x = 0.02 * rng.standard_normal(n)
    w = 2 * np.pi * 219.0
    k = np.arange(round(0.03 * FS)) / FS
    shape = -np.exp(-0.27 * w * k) * np.cos(w * np.sqrt(1 - 0.27**2) * k)
    period = round(0.009 * FS)
    for start in range(round(1 * FS), n - shape.size, round(8 * FS)):
        for i in range(start, min(n - shape.size, start + round(4 * FS)), period):
            x[i:i + shape.size] += shape
    return x


def cpu_time(fn) -> float:
    """CPU time of one call (all threads of this process), s."""
    t = time.process_time()
    fn()
    return time.process_time() - t


def make_runs(duration: float, tmp: Path) -> dict[str, Callable[[], object]]:
    """The timed calls, by name: the floors, `detect_stream` and each method's
    `detect_slips` (the session file for the stream is written into `tmp`)."""
    config = load_config()
    params = detection_params(config.detect)
    x = bench_signal(duration)
    det = config.detect
    sos = signal.butter(det.filter_order, [det.band_low_hz, det.band_high_hz],
                        btype="bandpass", fs=FS, output="sos")
    path = write_session(tmp / "bench.h5", subject=Subject("BENCH"),
                         mic=StreamData(x.astype(np.float32), StreamInfo(rate=FS, unit="V")))

    def read_and_filter() -> None:  # a fresh open: the read decompresses the stream
        with read_session(path) as s:
            signal.sosfiltfilt(sos, s.mic.read())

    def stream_detect() -> None:
        with read_session(path) as s:
            detect_stream(s.mic, chunk_s=det.chunk_s, overlap_s=det.overlap_s, **params)

    runs: dict[str, Callable[[], object]] = {
        "floor": lambda: signal.sosfiltfilt(sos, x), "floor_io": read_and_filter,
        "stream": stream_detect}
    runs.update({m: (lambda m=m: detect_slips(x, FS, method=m, **params))
                 for m in sorted(DETECTORS)})
    for fn in runs.values():  # warm-up: caches, imports
        fn()
    return runs


def one_round(runs: dict[str, Callable[[], object]]) -> dict[str, float]:
    """CPU time of each run once, s."""
    return {name: cpu_time(fn) for name, fn in runs.items()}


def serve(duration: float) -> int:
    """``--serve``: one round per line read from stdin, its times as a JSON line (the
    baseline tree's side of ``--baseline``)."""
    with tempfile.TemporaryDirectory() as tmp:
        runs = make_runs(duration, Path(tmp))
        print("ready", flush=True)
        for _ in sys.stdin:
            print(json.dumps(one_round(runs)), flush=True)
    return 0


def main(argv: list[str]) -> int:
    quick = "--quick" in argv
    duration = 20.0 if quick else 60.0
    rounds = int(argv[argv.index("--rounds") + 1]) if "--rounds" in argv else (
        3 if quick else 7)
    if "--serve" in argv:
        return serve(duration)
    baseline = argv[argv.index("--baseline") + 1] if "--baseline" in argv else None
    det = load_config().detect
    ok = True
    times: dict[str, list[float]] = {}
    base_times: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as stack:
        base = None
        if baseline:  # the same script importing vag from SRC, one round per request
            base = stack.enter_context(subprocess.Popen(
                [sys.executable, __file__, "--serve", *(["--quick"] if quick else [])],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                env={**os.environ, "PYTHONPATH": str(Path(baseline).resolve())}))
            assert base.stdin is not None and base.stdout is not None
            if base.stdout.readline().strip() != "ready":
                print(f"baseline {baseline}: the benchmark did not start there")
                return 1
        runs = make_runs(duration, Path(tmp))
        # Interleaved rounds (the machine is shared): each ratio compares runs made within
        # a second of each other; CPU time, so waiting for a core does not count.
        for _ in range(rounds):
            for name, t in one_round(runs).items():
                times.setdefault(name, []).append(t)
            if base is not None:
                base.stdin.write("round\n")
                base.stdin.flush()
                for name, t in json.loads(base.stdout.readline()).items():
                    base_times.setdefault(name, []).append(t)
        if base is not None:
            base.stdin.close()
    med = {name: statistics.median(v) for name, v in times.items()}

    def ratio(name: str, floor: str, of: dict[str, list[float]] = times) -> float:
        return statistics.median(a / b for a, b in zip(of[name], of[floor], strict=True))

    print(f"signal: {duration:g} s at {FS:g} Hz; CPU time, medians of {rounds} interleaved "
          f"rounds; load average {os.getloadavg()[0]:.2f}")
    print(f"floor (one sosfiltfilt pass): {med['floor']:.3f} s = "
          f"{med['floor'] / duration * 1e3:.2f} ms per s")
    for method in sorted(DETECTORS):
        r = ratio(method, "floor")
        print(f"detect_slips[{method}]: {med[method]:.3f} s = "
              f"{med[method] / duration * 1e3:.2f} ms per s of signal, {r:.2f}x the floor")
        if base_times:
            quotient = statistics.median(
                a / b for a, b in zip(times[method], base_times[method], strict=True))
            print(f"  baseline ({baseline}): {statistics.median(base_times[method]):.3f} s, "
                  f"{ratio(method, 'floor', base_times):.2f}x its floor; this tree / "
                  f"baseline {quotient:.3f}")
        if method == "matched" and method != det.method:  # issue 16: its own target
            ok &= r <= TARGET_RATIO
            print(f"{'PASS' if r <= TARGET_RATIO else 'FAIL'} target detect_slips[{method}] "
                  f"<= {TARGET_RATIO:g}x floor ({r:.2f}x; issue 16)")
        if method == det.method:
            ok &= r <= TARGET_RATIO
            print(f"{'PASS' if r <= TARGET_RATIO else 'FAIL'} target detect_slips[{method}] "
                  f"<= {TARGET_RATIO:g}x floor ({r:.2f}x)")
    r = ratio("stream", "floor_io")
    print(f"open + read + one sosfiltfilt pass: {med['floor_io']:.3f} s")
    print(f"open + detect_stream[{det.method}] from the file: {med['stream']:.3f} s, {r:.2f}x "
          "that floor")
    if base_times:
        print(f"  baseline ({baseline}): {ratio('stream', 'floor_io', base_times):.2f}x "
              "its floor")
    print(f"{'PASS' if r <= TARGET_RATIO else 'FAIL'} target detect_stream <= "
          f"{TARGET_RATIO:g}x (read + filter) ({r:.2f}x)")
    ok &= r <= TARGET_RATIO
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
