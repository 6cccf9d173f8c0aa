"""Slip detection on real knee backgrounds: model stick-slip injected into openvag recordings.

Not a speed benchmark (``run_all.py`` runs only ``bench_*.py``). For each openvag recording
(2 kHz, both groups; read from the dataset's zip) and each belt velocity, a 2 s burst of
the exact solver's stick-slip (`vag.simulate.inject`, the default knee of ``[model]``) is
added at a random start, at each SNR (burst RMS over the recording's RMS, both band-passed
100-900 Hz), and `detect_slips` runs with the shipped [detect] defaults. Per SNR it prints:

- slip recall: the share of true break-aways with a detected (not inferred) burst event
  within 2 ms, median and worst over the runs; ``recall+inf`` counts inferred slips too;
- crepitus found: runs with a burst of >= ``[count] crepitus_min_cycles`` cycles over the
  injected span;
- cycle-count error per burst: counted cycles (detected + inferred burst events) within the
  injected span minus the true break-aways, median |error| / truth, and the share of runs
  within max(3, 5 % of truth);
- false events beyond the untouched recording: burst events more than 2 ms from every true
  slip and from every event of the untouched recording, total (of them inferred) and the
  runs with at most one;
  per minute of untouched recording; and the runs with more than one, each with its false
  events, the inferred ones and those 2-4 ms from a true slip (at 5 mm/s, a 6.9 ms
  period, every event is within 3.5 ms of a true slip: there, 2-4 ms off is off the
  train's phase, not necessarily a mis-timed onset);
- the oracle (an upper reference for vag's detected slips): it knows the true template
  (one cycle of the injected waveform, band-passed) and the true break-away times, and
  finds a slip when the matched filter's largest value within the slot around its true
  time (vag's gate slot: +- min(``slot_tolerance_ms``, ``period_tolerance`` x period))
  exceeds a threshold set on the untouched recording so that random slots there exceed it
  as often as they hold a candidate above vag's ``gate_sigma`` (the same false-alarm rate
  per slot); its median recall;
- the single-slip matched filter (the earlier "oracle"): the true template alone,
  thresholded so that the untouched recording gives as many peaks above it as vag gives
  events there; no timing knowledge, so no bound for period tracking.

And, on the untouched recordings, events and burst events per minute.

Usage::

    python benchmarks/eval_real_background.py [--files N] [--zip PATH] [--set KEY=VALUE]
        [--seed S] [--out runs.csv]

``--files N`` takes N recordings, half from each group (default: all 89). ``--seed S``
draws other injections (burst starts; S = 0, the default, gives the documented runs), to
check a change on runs it was not studied on.
"""

from __future__ import annotations

import argparse
import sys
import zipfile
from pathlib import Path

import numpy as np
from scipy import signal

from vag.config import load_config
from vag.model import ModelParams
from vag.pipeline import detect as _detect
from vag.pipeline.detect import detect_slips, detection_params
from vag.pipeline.detectors import _engine
from vag.simulate.inject import inject_burst, model_burst

ZIP = Path(__file__).resolve().parents[2] / "shared/datasets/openvag/VAG_Signals89Share.zip"
if not ZIP.exists():
    ZIP = Path("/work/shared/datasets/openvag/VAG_Signals89Share.zip")
RATE = 2000.0
VELOCITIES_MM_S = (1.5, 2.5, 3.5, 5.0)
SNRS_DB = (12.0, 6.0, 3.0, 0.0)
BURST_S = 2.0
TOLERANCE_S = 0.002
BAND_HZ = (100.0, 900.0)


def read_openvag(path: Path, n_files: int | None = None) -> list[tuple[str, np.ndarray]]:
    """(name, samples) of the recordings in the zip; `n_files`: half of each group."""
    with zipfile.ZipFile(path) as z:
        names = sorted(n for n in z.namelist() if Path(n).name.startswith(("novag", "abvag")))
        if n_files is not None:
            ab = [n for n in names if Path(n).name.startswith("ab")]
            no = [n for n in names if Path(n).name.startswith("no")]
            k = n_files // 2
            pick = lambda group, m: [group[i] for i in  # noqa: E731
                                     np.linspace(0, len(group) - 1, m).round().astype(int)]
            names = pick(no, n_files - k) + pick(ab, k)
        return [(Path(n).name, np.loadtxt(z.open(n))) for n in names]


def near(a: np.ndarray, b: np.ndarray, tol: float = TOLERANCE_S) -> np.ndarray:
    """For each of `a`: is some element of sorted `b` within `tol`."""
    if b.size == 0:
        return np.zeros(a.size, dtype=bool)
    j = np.clip(np.searchsorted(b, a), 1, max(1, b.size - 1))
    d = np.minimum(np.abs(a - b[j - 1]), np.abs(a - b[np.minimum(j, b.size - 1)]))
    return d <= tol


def _bandpass(x: np.ndarray) -> np.ndarray:
    sos = signal.butter(4, BAND_HZ, btype="bandpass", fs=RATE, output="sos")
    return signal.sosfiltfilt(sos, x)


def oracle_peaks(x: np.ndarray, template: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and values of the matched filter's peaks (largest within 4 ms)."""
    h = template / np.linalg.norm(template)
    c = signal.correlate(_bandpass(x), h, mode="full")[h.size - 1:]
    peaks, _ = signal.find_peaks(c, distance=max(1, round(0.004 * RATE)))
    return peaks / RATE, c[peaks]


N_RANDOM_SLOTS = 4000
#: The oracle's template starts this many samples before the break-away.
LEAD = 2


def candidate_scores(x: np.ndarray, params: dict) -> tuple[np.ndarray, np.ndarray]:
    """vag's candidates on `x`: onset times (s) and scores (robust noise sds), as the
    period-aware stage sees them (internals of `vag.pipeline.detect`)."""
    p = _detect._resolve("envelope", params)
    plan = _detect._plan(RATE, p)
    det = _detect.DETECTORS["envelope"]
    outs = (_engine.process_block(x[a:b], a, s, e, x.size, plan, det.function,
                                  det.onset_fraction)
            for a, s, e, b in _engine.block_spans(x.size, plan))
    c = _engine.collect(outs)
    return c.onsets / RATE, _engine.candidate_scores(c, plan)


def slot_max(values: np.ndarray, centres_s: np.ndarray, half_s: float) -> np.ndarray:
    """Largest of `values` (one per sample) within +- `half_s` of each centre."""
    lo = np.clip(np.rint((centres_s - half_s) * RATE).astype(int), 0, values.size - 1)
    hi = np.clip(np.rint((centres_s + half_s) * RATE).astype(int), 0, values.size - 1)
    return np.array([values[a:b + 1].max() for a, b in zip(lo, hi, strict=True)])


def matched_output(x: np.ndarray, template: np.ndarray) -> np.ndarray:
    """The true template's matched filter, aligned so that a slip's onset is its peak."""
    h = template / np.linalg.norm(template)
    return signal.correlate(_bandpass(x), h, mode="full")[h.size - 1:]


def inferred_of(ev) -> np.ndarray:
    return np.asarray(getattr(ev, "inferred", np.zeros(ev.n_events, dtype=bool)), dtype=bool)


def run_file(name: str, x: np.ndarray, params: dict, model: ModelParams, min_cycles: int,
             seed: int) -> tuple[dict, list[dict]]:
    """The untouched recording's numbers and one row per (velocity, SNR)."""
    rng = np.random.default_rng(seed)
    base = detect_slips(x, RATE, **params)
    base_times = base.times_s
    # the oracle's false-alarm rate: the events above vag's threshold (nothing gated)
    n_threshold = detect_slips(x, RATE, **{**params, "gate_sigma": 1e9,
                                           "periodicity_min_events": 0}).n_events
    duration = x.size / RATE
    untouched = {"file": name, "minutes": duration / 60, "events": base.n_events,
                 "burst_events": int(base.in_burst.sum())}
    # the oracle's false-alarm rate per slot: random slots of the untouched recording holding
    # a candidate above vag's gate
    c_times, c_scores = candidate_scores(x, params)
    gated = np.sort(c_times[c_scores > params["gate_sigma"]])
    slots = np.sort(np.random.default_rng([seed, 1]).uniform(0.02, duration - 0.02,
                                                              N_RANDOM_SLOTS))
    rows = []
    for v in VELOCITIES_MM_S:
        burst = model_burst(model, velocity_mm_s=v, duration_s=BURST_S, sampling_rate=RATE)
        start = float(rng.uniform(0.3, duration - BURST_S - 0.3))
        # the oracle's template: one cycle of the band-passed injected waveform (<= 15 ms)
        y = _bandpass(burst.acceleration)
        k0 = round(burst.breakaway_s[len(burst.breakaway_s) // 2] * RATE)
        period = np.median(np.diff(burst.breakaway_s))
        template = y[k0 - LEAD:k0 + min(round(period * RATE), round(0.015 * RATE))]
        _, base_vals = oracle_peaks(x, template)
        order = np.sort(base_vals)[::-1]
        thr = order[min(n_threshold, order.size - 1)] if order.size else 0.0
        half = min(params["slot_tolerance_ms"] * 1e-3, params["period_tolerance"] * period)
        false_alarm = float(np.mean(near(slots, gated, half)))
        genie_thr = float(np.quantile(slot_max(matched_output(x, template), slots, half),
                                      1 - false_alarm))
        for snr in SNRS_DB:
            inj = inject_burst(x, RATE, burst, start_s=start, snr_db=snr, band_hz=BAND_HZ)
            truth = inj.breakaway_s
            ev = detect_slips(inj.mic, RATE, **params)
            inferred = inferred_of(ev)
            counted = ev.in_burst
            detected = counted & ~inferred
            found = np.sort(ev.times_s[detected])
            span = (ev.times_s >= inj.start_s - 0.01) & (ev.times_s <= inj.end_s + 0.01)
            n_counted = int(np.sum(counted & span))
            ids = np.unique(ev.burst_ids[counted & span])
            crep = bool(ids.size) and int(max(np.sum(ev.burst_ids == i) for i in ids)) >= min_cycles
            false = counted & ~near(ev.times_s, truth) & ~near(ev.times_s, base_times)
            ot, ov = oracle_peaks(inj.mic, template)
            genie = slot_max(matched_output(inj.mic, template), truth - LEAD / RATE,
                             half) > genie_thr
            rows.append({
                "file": name, "velocity_mm_s": v, "snr_db": snr, "n_truth": truth.size,
                "recall": float(np.mean(near(truth, found))),
                "recall_inferred": float(np.mean(near(truth, np.sort(ev.times_s[counted])))),
                "crepitus": crep, "count_error": n_counted - truth.size,
                "false_events": int(false.sum()),
                "false_inferred": int(np.sum(false & inferred)),
                "false_within_4ms": int(np.sum(false & near(ev.times_s, truth, 0.004))),
                "single_slip_recall": float(np.mean(near(truth, np.sort(ot[ov > thr])))),
                "oracle_recall": float(np.mean(genie)), "slot_false_alarm": false_alarm,
            })
    return untouched, rows


def report(rows: list[dict], untouched: list[dict]) -> None:
    import pandas as pd

    df = pd.DataFrame(rows)
    df["count_ok"] = df["count_error"].abs() <= np.maximum(3, 0.05 * df["n_truth"])
    df["rel_error"] = df["count_error"].abs() / df["n_truth"]
    n_files = df["file"].nunique()
    print(f"{n_files} recordings x {len(VELOCITIES_MM_S)} velocities {VELOCITIES_MM_S} mm/s, "
          f"{BURST_S:g} s bursts")
    u = pd.DataFrame(untouched)
    minutes = u["minutes"].sum()
    print("| SNR | median slip recall (worst) | recall+inf | oracle | single-slip MF "
          "| crepitus found | count ok | median abs count error | false events (inferred) "
          "| per minute | runs with <= 1 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for snr in SNRS_DB:
        d = df[df["snr_db"] == snr]
        print(f"| {snr:g} dB | {d['recall'].median():.2f} ({d['recall'].min():.2f}) "
              f"| {d['recall_inferred'].median():.2f} | {d['oracle_recall'].median():.2f} "
              f"| {d['single_slip_recall'].median():.2f} "
              f"| {int(d['crepitus'].sum())}/{len(d)} | {int(d['count_ok'].sum())}/{len(d)} "
              f"| {100 * d['rel_error'].median():.1f} % "
              f"| {int(d['false_events'].sum())} ({int(d['false_inferred'].sum())}) "
              f"| {d['false_events'].sum() / (minutes * len(VELOCITIES_MM_S)):.2f} "
              f"| {int((d['false_events'] <= 1).sum())}/{len(d)} |")
    print(f"oracle's false-alarm rate per slot (median over runs): "
          f"{df['slot_false_alarm'].median():.3f}")
    print(f"untouched recordings: {u['events'].sum() / minutes:.1f} events and "
          f"{u['burst_events'].sum() / minutes:.1f} burst events per minute "
          f"({minutes:.2f} min)")
    bad = df[df["false_events"] > 1].sort_values(["snr_db", "velocity_mm_s", "file"],
                                                 ascending=[False, True, True])
    print(f"runs with more than one false event: {len(bad)} (file, mm/s, dB: false events, "
          "of them inferred, of them 2-4 ms from a true slip)")
    for r in bad.itertuples():
        print(f"  {r.file} {r.velocity_mm_s:g} {r.snr_db:g}: {r.false_events}, "
              f"{r.false_inferred}, {r.false_within_4ms}")
    for col, what in (("recall", "vag"), ("oracle_recall", "oracle")):
        by_v = df.groupby(["snr_db", "velocity_mm_s"])[col].median().unstack()
        print(f"median recall, {what}, by SNR (rows) and velocity (columns):")
        print(by_v.to_string(float_format=lambda v: f"{v:.2f}"))


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", type=int, default=None)
    parser.add_argument("--zip", type=Path, default=ZIP)
    parser.add_argument("--set", action="append", default=[], dest="overrides")
    parser.add_argument("--out", type=Path, default=None, help="write the runs as CSV")
    parser.add_argument("--seed", type=int, default=0,
                        help="other injections (0: the documented runs)")
    args = parser.parse_args(argv)
    config = load_config(None, args.overrides)
    params = detection_params(config.detect)
    model = ModelParams.from_config(config.model)
    recordings = read_openvag(args.zip, args.files)
    untouched, rows = [], []
    for k, (name, x) in enumerate(recordings):
        u, r = run_file(name, x, params, model, config.count.crepitus_min_cycles,
                        seed=k + 1000 * args.seed)
        untouched.append(u)
        rows += r
    report(rows, untouched)
    if args.out:
        import pandas as pd

        pd.DataFrame(rows).to_csv(args.out, index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
