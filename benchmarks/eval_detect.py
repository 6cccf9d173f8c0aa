"""Accuracy of the slip detector and the cycle count on simulated sessions.

Not a speed benchmark (``run_all.py`` runs only ``bench_*.py``): it simulates sessions
with `vag.simulate.simulate_session` over microphone rates, rig gains, noise levels and
subject ages, runs `detect_stream` on each microphone stream and counts cycles within the
true motions (``/truth``; so segmentation errors do not enter: the end-to-end test is
``benchmarks/eval_accuracy.py``), and prints per setting:

- event recall and precision (a detected burst event within 2 ms of a true break-away),
- the median onset error, ms,
- the share of motions with |n_cycles - truth| <= max(3, 5 % of truth), with the truth
  every slip of the motion and, beside it, only the slips of trains
  (`vag.simulate.truth.train_slips`: runs of >= ``min_burst_events`` slips with gaps of
  at most ``max_event_gap_ms``; the count target of issue 13),
- crepitus false positives and negatives against ``/truth/motion_crepitus``.

Usage::

    python benchmarks/eval_detect.py [--quick] [--method envelope|matched] [--set KEY=VALUE]
        [--drift F] [--patchy] [--case drift-patchy [--sessions N] [--first-seed S] [--debug]]

``--set`` overrides a config key (e.g. ``--set detect.threshold_sigma=6``; ``simulate.*``
keys change the simulated sessions). ``--drift F`` sets the rig gain's slow drift to at
most +-F (``simulate.gain_drift_fraction``, 0.1 by default); ``--patchy`` gives the knees
patchy friction (`vag.simulate.friction.FrictionPatches` with its defaults). ``--case
drift-patchy`` runs only the hard case of issue 13: 20 kHz, 6 dB SNR, gain drifting by
+-60 % (or ``--drift``), patchy friction, N sessions (default 10, 2 motion pairs each)
of subjects aged 22-80, and prints the share of motions counted within max(3, 5 %) and
each motion outside it (seed, start, slips of trains, count; with ``--debug`` also its
bursts, the runs of slips it missed and its false events, to study it).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
from pathlib import Path

import numpy as np

from vag.config import load_config
from vag.io import read_session
from vag.pipeline.count import count_cycles
from vag.pipeline.detect import detect_stream, detection_params
from vag.simulate import default_subject, read_truth, simulate_session
from vag.simulate.friction import FrictionPatches
from vag.simulate.truth import train_slips

TOLERANCE_S = 0.002


def nearest_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from each of `a` to the nearest of sorted `b` (inf when `b` is empty)."""
    if b.size == 0:
        return np.full(a.size, np.inf)
    j = np.clip(np.searchsorted(b, a), 1, max(1, b.size - 1))
    left = np.abs(a - b[j - 1])
    right = np.abs(a - b[np.minimum(j, b.size - 1)])
    return np.minimum(left, right)


def motion_dump(ev, slips: np.ndarray, in_train: np.ndarray, start: float, end: float,
                min_run: int = 5) -> list[str]:
    """Lines that show why a motion's count is off: its bursts (span, events, inferred,
    counted_by), the runs of >= `min_run` slips of trains that no burst event is within
    2 ms of (start, slips, median gap) and the burst events 2 ms from every true slip."""
    b = ev.bursts
    by = b.counted_by or ("events",) * b.start_s.size
    n_inf = b.n_inferred if b.n_inferred is not None else np.zeros(b.start_s.size, int)
    lines = [f"    burst {k}: {b.start_s[k]:.3f}-{b.end_s[k]:.3f} s, {b.n_events[k]} events "
             f"({n_inf[k]} inferred), {by[k]}"
             for k in np.flatnonzero((b.end_s >= start) & (b.start_s <= end))]
    found = np.sort(ev.times_s[ev.in_burst])
    st = slips[in_train & (slips >= start) & (slips <= end)]
    missed = nearest_distance(st, found) > TOLERANCE_S
    edges = np.flatnonzero(np.diff(np.concatenate(([0], missed.astype(int), [0]))))
    for a, z in zip(edges[::2], edges[1::2], strict=True):
        if z - a >= min_run:
            lines.append(f"    missed {z - a} slips from {st[a]:.3f} s, gaps "
                         f"{np.median(np.diff(st[a:z])) * 1e3:.1f} ms")
    mine = found[(found >= start) & (found <= end)]
    false = mine[nearest_distance(mine, slips) > TOLERANCE_S]
    if false.size:
        lines.append(f"    {false.size} burst events off every slip, from "
                     f"{', '.join(f'{x:.3f}' for x in false[:6])} s")
    lines.append(f"    {int(missed.sum())} of {st.size} slips of trains missed")
    return lines


def evaluate(path: Path, config, method: str, debug: bool = False) -> dict:
    det = config.detect
    with read_session(path) as s:
        truth = read_truth(s)
        ev = detect_stream(s.mic, method=method, chunk_s=det.chunk_s, overlap_s=det.overlap_s,
                           **detection_params(det))
    slips = np.sort(np.asarray(truth["slip_times_s"], dtype=float))
    found = ev.times_s[ev.in_burst]
    d_truth = nearest_distance(slips, found)
    d_found = nearest_distance(found, slips)
    err = []
    if found.size and slips.size:
        j = np.clip(np.searchsorted(slips, found), 1, max(1, slips.size - 1))
        cand = np.stack([slips[j - 1], slips[np.minimum(j, slips.size - 1)]])
        k = np.argmin(np.abs(found[None, :] - cand), axis=0)
        err = (found - cand[k, np.arange(found.size)])[np.abs(d_found) <= TOLERANCE_S]
    counts = count_cycles(ev, truth["motion_start_s"], truth["motion_end_s"],
                          min_cycles=config.count.crepitus_min_cycles,
                          start_skip_s=config.count.crepitus_skip_s)
    true_n = np.asarray(truth["motion_n_cycles"])
    ok = np.abs(counts.n_cycles - true_n) <= np.maximum(3, 0.05 * true_n)
    # the count target of issue 13: the slips of trains (>= min_burst_events within
    # max_event_gap_ms gaps, `train_slips`); a lone break-away is no cycle of a train
    in_train = train_slips(slips, max_gap_s=det.max_event_gap_ms * 1e-3,
                           min_slips=det.min_burst_events)
    starts, ends = np.asarray(truth["motion_start_s"]), np.asarray(truth["motion_end_s"])
    train_n = np.array([int(np.count_nonzero(in_train & (slips >= a) & (slips <= b)))
                        for a, b in zip(starts, ends, strict=True)])
    ok_trains = np.abs(counts.n_cycles - train_n) <= np.maximum(3, 0.05 * train_n)
    true_crep = np.asarray(truth["motion_crepitus"], dtype=bool)
    return {
        "hits_truth": int(np.sum(d_truth <= TOLERANCE_S)), "n_truth": int(slips.size),
        "hits_found": int(np.sum(d_found <= TOLERANCE_S)), "n_found": int(found.size),
        "onset_errors": np.asarray(err), "motions_ok": int(ok.sum()), "motions": int(ok.size),
        "motions_ok_trains": int(ok_trains.sum()),
        "slips_in_trains": int(np.count_nonzero(in_train)),
        "crep_fp": int(np.sum(counts.crepitus & ~true_crep)),
        "crep_fn": int(np.sum(~counts.crepitus & true_crep)),
        "worst": [(int(t), int(n)) for t, n, o in zip(true_n, counts.n_cycles, ok,
                                                      strict=True) if not o],
        # per motion outside the target against the slips of trains: (start s, truth, count)
        "worst_trains": [(round(float(a), 2), int(t), int(n)) for a, t, n, o in zip(
            starts, train_n, counts.n_cycles, ok_trains, strict=True) if not o],
        "dumps": [motion_dump(ev, slips, in_train, a, b) if debug else [] for a, b, o in zip(
            starts, ends, ok_trains, strict=True) if not o],
        "clicks_in_bursts": int(np.sum(nearest_distance(
            np.asarray(truth.get("click_times_s", np.zeros(0)), float), found) <= 0.001)),
    }


def report(label: str, rows: list[dict]) -> None:
    ht = sum(r["hits_truth"] for r in rows)
    nt = sum(r["n_truth"] for r in rows)
    hf = sum(r["hits_found"] for r in rows)
    nf = sum(r["n_found"] for r in rows)
    errs = np.concatenate([r["onset_errors"] for r in rows]) if rows else np.zeros(0)
    mo = sum(r["motions_ok"] for r in rows)
    mt = sum(r["motions_ok_trains"] for r in rows)
    m = sum(r["motions"] for r in rows)
    fp = sum(r["crep_fp"] for r in rows)
    fn = sum(r["crep_fn"] for r in rows)
    worst = [w for r in rows for w in r["worst"]]
    print(f"{label:<28} recall {ht / max(nt, 1):.4f}  precision {hf / max(nf, 1):.4f}  "
          f"onset error median {np.median(errs) * 1e3 if errs.size else float('nan'):+.3f} ms "
          f"(|.| p95 {np.percentile(np.abs(errs), 95) * 1e3 if errs.size else float('nan'):.3f})"
          f"  motions ok {mo}/{m} = {mo / max(m, 1):.3f} (slips of trains: {mt}/{m} = "
          f"{mt / max(m, 1):.3f})  crepitus FP {fp} FN {fn}"
          + (f"  misses (truth, found): {worst[:4]}" if worst else ""), flush=True)


def drift_patchy(config, method: str, n_sessions: int, patches: FrictionPatches | None,
                 drift: float = 0.6, first_seed: int = 2000, debug: bool = False,
                 ) -> list[dict]:
    """The hard case: 20 kHz, 6 dB, gain drift +-60 %, patchy friction; one row per session."""
    config = config.replace("simulate", gain_drift_fraction=drift)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, age in enumerate(np.linspace(22.0, 80.0, n_sessions)):
            path = Path(tmp) / f"p{k}.h5"
            seed = first_seed + k
            subject = default_subject(config=config, seed=seed, age_years=float(age))
            simulate_session(path, subject=subject, config=config, seed=seed,
                             n_motion_pairs=2, mic_rate_hz=20e3, snr_db=6.0,
                             friction_patches=patches)
            rows.append(evaluate(path, config, method, debug) | {"seed": seed})
            path.unlink()
    return rows


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--method", default=None)
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--drift", type=float, default=None)
    parser.add_argument("--patchy", action="store_true")
    parser.add_argument("--case", choices=["drift-patchy"], default=None)
    parser.add_argument("--sessions", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=2000,
                        help="drift-patchy: seed of the first session (2000: the tuned set; "
                             "others are sessions the detector was not tuned on)")
    parser.add_argument("--debug", action="store_true",
                        help="drift-patchy: per motion outside the target, its bursts, "
                             "missed runs of slips and false events")
    args = parser.parse_args(argv)
    config = load_config(None, args.overrides)
    if args.drift is not None:
        config = config.replace("simulate", gain_drift_fraction=args.drift)
    patches = FrictionPatches() if args.patchy or args.case else None
    method = args.method or config.detect.method
    if args.case == "drift-patchy":
        print(f"method {method}; 20 kHz, 6 dB, gain drift {args.drift or 0.6:g}, {patches}; "
              f"{args.sessions} sessions of 2 motion pairs; overrides {args.overrides}")
        rows = drift_patchy(config, method, args.sessions, patches,
                            0.6 if args.drift is None else args.drift, args.first_seed,
                            args.debug)
        report(f"drift {args.drift or 0.6:g}, patchy, 6 dB, seeds {args.first_seed}+", rows)
        for r in rows:  # each motion outside the target, to study one by one
            for (start, truth, count), dump in zip(r["worst_trains"], r["dumps"], strict=True):
                print(f"  seed {r['seed']}, motion from {start} s: slips of trains {truth}, "
                      f"counted {count}", *dump, sep="\n")
        return 0
    ages = [25.0, 45.0, 65.0] if args.quick else [22.0, 35.0, 50.0, 65.0, 80.0]
    pairs = 2
    print(f"method {method}; {pairs} motion pairs per session; ages {ages}; "
          f"overrides {args.overrides}; gain drift {config.simulate.gain_drift_fraction:g}; "
          f"patches {patches}")
    settings = [  # (label, mic rate, snr dB, rig gain)
        *[(f"{r / 1000:g} kHz, 20 dB", r, 20.0, None) for r in (8e3, 20e3, 50e3, 100e3)],
        *[(f"20 kHz, gain {g:g}", 20e3, 20.0, g) for g in (0.02, 20.0)],  # HS5 range: <= ~20
        *[(f"20 kHz, {snr:g} dB", 20e3, snr, None) for snr in (12.0, 6.0)],
    ]
    if args.quick:
        settings = [settings[1], settings[3], settings[6]]
    everything: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, ((label, rate, snr, gain), age) in enumerate(
                itertools.product(settings, ages)):
            if age == ages[0]:
                rows: list[dict] = []
            path = Path(tmp) / f"s{k}.h5"
            seed = 1000 + k
            subject = default_subject(config=config, seed=seed, age_years=age)
            simulate_session(path, subject=subject, config=config, seed=seed,
                             n_motion_pairs=pairs, mic_rate_hz=rate, snr_db=snr,
                             rig_gain=gain, friction_patches=patches)
            rows.append(evaluate(path, config, method))
            path.unlink()
            if age == ages[-1]:
                report(label, rows)
                everything += rows
    report("all", everything)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
