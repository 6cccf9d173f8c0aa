"""Benchmark of ``vag process`` as users run it, against the I/O floor (issue 16).

A held-out session (not a sample recording) is simulated first: ``vag simulate session``
with 4 motion pairs at 3, 6, 9 and 14 deg/s, 20 kHz mic and 1 kHz goniometer (int16,
seed 16; 127 s). Then, in interleaved rounds, each a fresh whole process:

- the floor: ``python benchmarks/io_floor.py SESSION`` (read both streams, one
  ``sosfiltfilt`` band-pass of the mic; interpreter start and imports included);
- ``python -m vag process SESSION --out DIR --no-report``;
- ``python -m vag process SESSION --out DIR`` (report.html and figures included); with
  more than one CPU it draws the report on a standby process, its figures side by side
  (docs/reports.md), so the same command held to one CPU is timed beside it
  (``report_1cpu``, Linux).

Wall clock and CPU time (user + system of the child, from ``os.wait4``) are taken for
each; the ratios are medians over rounds of the per-round ratios, so each compares runs
made seconds apart on this shared machine. Targets: with the report <= 2x the floor,
without <= 1.25x.

Then a warm worker (one child process, imports paid once, as in ``vag batch``): the
per-session cost of `vag.batch.jobs.process_file` with and without the report, against
the floor's work done in that same process (read + band-pass) and against the whole
floor process measured above. Target: with the report (a batch writes one per session)
<= 1.3x the whole-process floor (see benchmarks/README.md for what each ratio means).

With ``--openvag DIR`` (a folder from ``vag import VAG_Signals89/ --out DIR --preset
openvag``), ``vag batch DIR --jobs 2 --force`` with and without reports, interleaved.
Target: with reports under 40 s.

With ``--baseline SRC`` (another tree's ``src``, e.g. ``git archive`` of the commit
before a change), its ``vag process`` runs in the same rounds (``PYTHONPATH=SRC``).

Usage: ``python benchmarks/bench_process.py [--rounds N] [--openvag DIR] [--baseline
SRC]`` (5 rounds; ``--quick``: 3).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SIMULATE = ["--motions", "4", "--velocity-deg-s", "3", "--velocity-deg-s", "6",
            "--velocity-deg-s", "9", "--velocity-deg-s", "14", "--mic-rate", "20000",
            "--seed", "16", "--subject-id", "HELD16"]
#: The children's environment. Bytecode caches are allowed: with PYTHONDONTWRITEBYTECODE
#: (set in some shells here) every process compiles each vag module from source again,
#: ~0.1 s of CPU per start that a user's installed package never pays, and more for
#: `vag process` (which imports more of vag) than for the floor.
ENV = {**{k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"},
       "MPLBACKEND": "Agg"}

#: Whether a child can be held to one CPU (Linux): the "report_1cpu" row.
ONE_CPU = hasattr(os, "sched_setaffinity") and len(os.sched_getaffinity(0)) > 1

#: In the warm worker: time each kind of work in turn, after one warm-up of each.
WARM_CODE = """
import json, sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from io_floor import floor
from vag.batch.jobs import process_file
from vag.config import load_config
import vag.report  # what the fork server preloads for a batch with reports
session, out, rounds = Path(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4])
config = load_config()
runs = {"floor": lambda: floor(session),
        "no_report": lambda: process_file(session, out / "a", config=config, report=False),
        "report": lambda: process_file(session, out / "b", config=config, report=True)}
times = {k: [] for k in runs}
for fn in runs.values():
    fn()
for _ in range(rounds):
    for k, fn in runs.items():
        w, c = time.perf_counter(), time.process_time()
        fn()
        times[k].append((time.perf_counter() - w, time.process_time() - c))
print(json.dumps(times))
"""


def run_rusage(cmd: list[str], env: dict[str, str] | None = None, *,
               one_cpu: bool = False) -> tuple[float, float]:
    """Run `cmd` as a child; (wall s, CPU s of that child and the children it waited for:
    user + system, os.wait4). `one_cpu`: the child may run on one CPU only (its affinity),
    so `vag process` draws its report in turn, in the process."""
    start = time.perf_counter()
    pin = (lambda: os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})) if one_cpu \
        else None
    child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             env=env or ENV, preexec_fn=pin)
    err = child.stderr.read()
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    child.stderr.close()
    if child.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{err.decode(errors='replace')}")
    return wall, usage.ru_utime + usage.ru_stime


def ratio(num: list[tuple[float, float]], den: list[tuple[float, float]], k: int) -> float:
    """Median over rounds of num / den (k = 0: wall clock, 1: CPU)."""
    return statistics.median(a[k] / b[k] for a, b in zip(num, den, strict=True))


def med(values: list[tuple[float, float]], k: int) -> float:
    return statistics.median(v[k] for v in values)


def verdict(ok: bool, text: str) -> bool:
    print(f"{'PASS' if ok else 'FAIL'} {text}")
    return ok


def main(argv: list[str]) -> int:
    rounds = int(argv[argv.index("--rounds") + 1]) if "--rounds" in argv else (
        3 if "--quick" in argv else 5)
    openvag = Path(argv[argv.index("--openvag") + 1]) if "--openvag" in argv else None
    # Another source tree (e.g. a `git archive` of the commit before a change) run in the
    # same rounds: before and after measured side by side.
    baseline = argv[argv.index("--baseline") + 1] if "--baseline" in argv else None
    base_env = {**ENV, "PYTHONPATH": str(Path(baseline).resolve())} if baseline else ENV
    py = sys.executable
    ok = True
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory(prefix="vag-bench-process-") as tmp:
        tmp = Path(tmp)
        session = tmp / "held16.h5"
        run_rusage([py, "-m", "vag", "simulate", "session", "--out", str(session), *SIMULATE])
        cmds = {
            "floor": [py, str(HERE / "io_floor.py"), str(session)],
            "no_report": [py, "-m", "vag", "process", str(session), "--out",
                          str(tmp / "out_a"), "--no-report"],
            "report": [py, "-m", "vag", "process", str(session), "--out", str(tmp / "out_b")],
        }
        envs = dict.fromkeys(cmds, ENV)
        # With more than one CPU `vag process` draws its report on a standby process, its
        # figures side by side (docs/reports.md): the same command on one CPU beside it.
        pinned = {"report_1cpu"} if ONE_CPU else set()
        if pinned:
            cmds["report_1cpu"] = [*cmds["report"][:6], str(tmp / "out_c")]
            envs["report_1cpu"] = ENV
        if baseline:
            for key in ("no_report", "report"):
                cmds[f"base_{key}"] = [*cmds[key][:6], str(tmp / f"base_{key}"),
                                       *cmds[key][7:]]
                envs[f"base_{key}"] = base_env
        for key, cmd in cmds.items():  # warm-up: page cache, .pyc files, output folders
            run_rusage(cmd, envs[key], one_cpu=key in pinned)
        times: dict[str, list[tuple[float, float]]] = {k: [] for k in cmds}
        for _ in range(rounds):
            for key, cmd in cmds.items():
                times[key].append(run_rusage(cmd, envs[key], one_cpu=key in pinned))
        summary = json.loads((tmp / "out_b" / "summary.json").read_text())
        print(f"session: {summary['duration_s']:.1f} s at {summary['mic_rate_hz']:g} Hz, "
              f"two streams, {summary['n_events']} slips; whole processes, medians of "
              f"{rounds} interleaved rounds (wall s / CPU s):")
        for key in cmds:
            print(f"  {key:16s} {med(times[key], 0):6.2f} s wall  {med(times[key], 1):6.2f} s "
                  f"CPU  ({', '.join(f'{w:.2f}' for w, _ in times[key])})")
        for key, target in (("report", 2.0), ("no_report", 1.25)):
            rw, rc = ratio(times[key], times["floor"], 0), ratio(times[key], times["floor"], 1)
            label = "vag process" + (" --no-report" if key == "no_report" else " (report)")
            print(f"{label}: {rw:.2f}x the floor (wall clock), {rc:.2f}x (CPU)")
            ok &= verdict(rw <= target, f"target {label} <= {target:g}x floor: {rw:.2f}x "
                          f"(CPU {rc:.2f}x)")
            if key == "report" and pinned:
                pw = ratio(times["report_1cpu"], times["floor"], 0)
                pc = ratio(times["report_1cpu"], times["floor"], 1)
                print(f"  on one CPU (drawn in turn): {pw:.2f}x (wall), {pc:.2f}x (CPU)")
            if baseline:
                bw = ratio(times[f"base_{key}"], times["floor"], 0)
                bc = ratio(times[f"base_{key}"], times["floor"], 1)
                print(f"  baseline ({baseline}): {bw:.2f}x (wall), {bc:.2f}x (CPU)")

        out = subprocess.run([py, "-c", WARM_CODE, str(HERE), str(session), str(tmp / "warm"),
                              str(rounds)], capture_output=True, text=True, env=ENV)
        if out.returncode:
            raise SystemExit(f"warm worker failed:\n{out.stderr}")
        warm = json.loads(out.stdout.strip().splitlines()[-1])
        floor_w, floor_c = med(times["floor"], 0), med(times["floor"], 1)
        print(f"warm worker (imports paid once), medians of {rounds} rounds:")
        for key in ("floor", "no_report", "report"):
            w, c = med(warm[key], 0), med(warm[key], 1)
            extra = "" if key == "floor" else (
                f"; {ratio(warm[key], warm['floor'], 0):.2f}x the in-process floor, "
                f"{w / floor_w:.2f}x the whole-process floor ({c / floor_c:.2f}x CPU)")
            print(f"  {key:10s} {w:6.3f} s wall  {c:6.3f} s CPU{extra}")
        # A batch writes each session's report: that is its per-session cost.
        per_session = med(warm["report"], 0) / floor_w
        ok &= verdict(per_session <= 1.3, f"target batch per session (warm worker, report "
                      f"included) <= 1.3x the whole-process floor: {per_session:.2f}x")

        if openvag is not None:
            ok &= bench_openvag(openvag, tmp, rounds, base_env if baseline else None)
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    return 0 if ok else 1


def bench_openvag(folder: Path, tmp: Path, rounds: int, base_env: dict[str, str] | None
                  ) -> bool:
    """``vag batch FOLDER --jobs 2`` with and without reports (and with reports by the
    baseline tree, if given), interleaved rounds."""
    py = sys.executable
    n = len(list(folder.glob("*.h5")))
    cmds = {key: [py, "-m", "vag", "batch", str(folder), "--out", str(tmp / f"ov_{key}"),
                  "--jobs", "2", "--force", "--quiet", *extra]
            for key, extra in (("report", []), ("no_report", ["--no-report"]))}
    envs = dict.fromkeys(cmds, ENV)
    if base_env is not None:
        cmds["base_report"] = [*cmds["report"][:6], str(tmp / "ov_base"), *cmds["report"][7:]]
        envs["base_report"] = base_env
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in cmds}
    for _ in range(max(1, rounds // 2)):
        for key, cmd in cmds.items():
            times[key].append(run_rusage(cmd, envs[key]))
    for key in cmds:
        print(f"openvag ({n} recordings) vag batch --jobs 2"
              f"{' --no-report' if key == 'no_report' else ''}"
              f"{' (baseline)' if key.startswith('base') else ''}: median "
              f"{med(times[key], 0):.1f} s ({', '.join(f'{w:.1f}' for w, _ in times[key])})")
    wall = med(times["report"], 0)
    return verdict(wall < 40, f"target openvag batch --jobs 2 with reports < 40 s: {wall:.1f} s")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
