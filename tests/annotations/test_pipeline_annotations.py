"""What BAD annotations do to processing: the cough is counted without them, not with."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from vag.io.annotations import Annotation, Annotations, write_annotations
from vag.pipeline import process_session, write_outputs
from vag.pipeline.detect import detect_slips

COUGH = Annotation(5.95, 0.8, "BAD_cough")


def test_the_cough_is_counted_as_stick_slip_without_the_annotation(cough_session, cough_span_s,
                                                                    config):
    m = process_session(cough_session, config=config).motions
    assert list(m["direction"]) == ["up", "down", "up", "down"]
    assert list(m["crepitus"]) == [False, False, True, False]
    n_cough = int(np.ceil((cough_span_s[1] - cough_span_s[0]) / 0.012))
    assert m["n_lasting_cycles"][2] == pytest.approx(n_cough, abs=3)


def test_with_the_annotation_the_cough_is_not_counted(cough_session, plain_session, config):
    plain = process_session(plain_session, config=config)
    write_annotations(cough_session, Annotations((COUGH,)))
    result = process_session(cough_session, config=config)
    events, m, s = result.events, result.motions, result.summary
    inside = (events["time_s"] >= COUGH.onset) & (events["time_s"] <= COUGH.end)
    assert not inside.any()
    # Motion 3 keeps only 0.55 s before and 0.66 s after the span (< 1 s): excluded.
    assert m.loc[2, "flags"] == "excluded" and m.loc[2, "annotation"] == "BAD_cough"
    assert m.loc[2, "crepitus"] == "" and pd_na(m.loc[2, "n_cycles"])
    assert list(m["crepitus"]) == ["false", "false", "", "false"]
    assert not s["crepitus"]
    assert (s["n_upward_motions"], s["n_upward_with_crepitus"]) == (1, 0)
    assert s["annotations"]["n_motions_excluded"] == 1
    assert s["annotations"]["applied"] == [{"onset_s": 5.95, "duration_s": 0.8,
                                            "description": "BAD_cough", "kind": "bad"}]
    assert s["annotations_sha256"] == Annotations((COUGH,)).sha256()
    # Outside the span, the events are those of the recording without the cough (the
    # cough's filter ringing reaches a little past the span).
    far = np.abs(events["time_s"] - 6.35) > 0.5
    base = plain.events["time_s"]
    base_far = base[(np.abs(base - 6.35) > 0.5)]
    np.testing.assert_allclose(events["time_s"][far], base_far, atol=1e-9)


def pd_na(value):
    import pandas as pd

    return value is pd.NA or (isinstance(value, float) and np.isnan(value))


def test_a_motion_is_cut_when_enough_is_left(cough_session, config):
    write_annotations(cough_session, Annotations((COUGH,)))
    cfg = config.replace("segment", min_duration_s=0.4)
    m = process_session(cough_session, config=cfg).motions
    row = m.iloc[2]
    assert row["flags"] == "cut" and row["annotation"] == "BAD_cough"
    # The longer part after the span, 6.75 s to the motion's end (7.41 s), is kept.
    assert row["t_start_s"] == pytest.approx(COUGH.end, abs=0.003)
    assert row["t_end_s"] == pytest.approx(7.412, abs=0.003)
    # Angles and speed are those of the part kept (the knee was at 90 deg at 5.4 s).
    assert 38.0 < row["angle_end_deg"] < row["angle_start_deg"] < 70.0
    assert row["mean_angular_velocity_deg_s"] == pytest.approx(
        (row["angle_start_deg"] - row["angle_end_deg"]) / (row["t_end_s"] - row["t_start_s"]),
        rel=1e-9)
    assert row["crepitus"] == "false" and row["n_cycles"] <= 3


def test_every_upward_motion_excluded_is_no_usable_motion(cough_session, config, tmp_path):
    write_annotations(cough_session, Annotations((Annotation(0.3, 2.2, "BAD_moved early"),
                                                  Annotation(5.3, 2.3, "BAD_cough"))))
    result = process_session(cough_session, config=config)
    s, m = result.summary, result.motions
    assert list(m["flags"]) == ["excluded", "", "excluded", ""]
    assert s["crepitus"] is None
    assert s["bifurcation_method"] == "not estimable: no usable motion"
    assert s["n_upward_motions"] == 0
    assert any("no usable motion" in w for w in s["warnings"])
    write_outputs(result, tmp_path / "out")  # it writes, with a null crepitus


def test_notes_change_no_count(plain_session, config, tmp_path):
    noted = tmp_path / "noted.h5"
    shutil.copyfile(plain_session, noted)
    write_annotations(noted, Annotations((Annotation(3.0, 1.0, "subject talked"),)))
    a = process_session(plain_session, config=config)
    b = process_session(noted, config=config)
    assert a.motions.equals(b.motions) and a.events.equals(b.events)
    assert "annotations" not in a.summary
    assert b.summary["annotations"]["n_notes"] == 1
    assert b.summary["annotations"]["n_motions_excluded"] == 0
    assert b.summary["streams_sha256"] != b.summary["input_sha256"]
    drop = {"annotations", "annotations_sha256", "streams_sha256", "input", "input_sha256",
            "created_utc"}
    assert {k: v for k, v in a.summary.items() if k not in drop} == \
        {k: v for k, v in b.summary.items() if k not in drop}


def test_the_noise_floor_ignores_a_bad_span():
    rng = np.random.default_rng(0)
    rate = 8000.0
    t = np.arange(int(40 * rate)) / rate
    quiet = 0.01 * rng.standard_normal(t.size)
    wn, xi = 2 * np.pi * 219.0, 0.27
    tau = np.arange(int(0.03 * rate)) / rate
    shape = np.exp(-xi * wn * tau) * np.sin(wn * np.sqrt(1 - xi**2) * tau)
    slips = np.arange(2.0, 38.0, 0.5)
    for s in slips:
        i = int(s * rate)
        quiet[i:i + shape.size] += 0.2 * shape
    loud = quiet.copy()
    span = (10.0, 30.0)  # 20 s of loud noise: longer than the noise window
    inside = (t >= span[0]) & (t <= span[1])
    loud[inside] += 1.0 * rng.standard_normal(int(inside.sum()))
    params = {"noise_window_s": 10.0}
    free = detect_slips(quiet, rate, exclude_s=[span], **params)
    marked = detect_slips(loud, rate, exclude_s=[span], **params)
    unmarked = detect_slips(loud, rate, **params)
    for ev in (free, marked):
        assert not ((ev.times_s >= span[0] - 0.05) & (ev.times_s <= span[1] + 0.05)).any()
    far = lambda ev: np.abs(ev.times_s - 20.0) > 10.5  # noqa: E731
    np.testing.assert_array_equal(free.times_s[far(free)], marked.times_s[far(marked)])
    # the same noise floor (to the leak of the loud stretch's filter ringing into the
    # frames beside the span)
    np.testing.assert_allclose(free.noise_levels[far(free)], marked.noise_levels[far(marked)],
                               rtol=1e-4)
    # every slip outside the span is found; without the annotation the loud stretch adds
    # events of its own
    outside = slips[(slips < span[0] - 0.5) | (slips > span[1] + 0.5)]
    assert np.min(np.abs(marked.times_s[:, None] - outside[None, :]), axis=0).max() < 0.01
    assert unmarked.n_events > 10 * marked.n_events
    # ... but hardly moves the noise floor far outside it: the floor follows the quiet
    # frames nearest in time (measured +2 %; the whole-recording cap it replaced
    # was lifted by the loud stretch everywhere)
    ratio = unmarked.noise_levels[far(unmarked)] / np.median(marked.noise_levels[far(marked)])
    assert ((ratio > 0.85) & (ratio < 1.2)).all(), np.quantile(ratio, [0, 1])


def test_chunked_detection_excludes_exactly_as_whole(cough_session, config):
    from vag.io import read_session
    from vag.pipeline.detect import detect_stream, detection_params

    params = detection_params(config.detect)
    with read_session(cough_session) as s:
        whole = detect_slips(s.mic.read(), s.mic.rate, exclude_s=[(5.95, 6.75)], **params)
        chunked = detect_stream(s.mic, exclude_s=[(5.95, 6.75)], chunk_s=1.0,
                                overlap_s=config.detect.overlap_s, **params)
    np.testing.assert_array_equal(whole.times_s, chunked.times_s)
    np.testing.assert_array_equal(whole.noise_levels, chunked.noise_levels)
    assert whole.n_events > 0


def test_no_slip_is_inferred_inside_a_bad_span_of_a_train():
    """A regular train on both sides of a short BAD span: no event, found or inferred, in it.

    (`drop_tracked_in_spans` removes any slip the period-aware grouping infers in a span; on
    this clean train the grouping infers none there by itself, so this checks the outcome,
    and `test_drop_tracked_in_spans_renumbers_bursts` the removal.)"""
    rng = np.random.default_rng(3)
    rate = 8000.0
    mic = 0.01 * rng.standard_normal(int(4.0 * rate))
    wn, xi = 2 * np.pi * 219.0, 0.27
    tau = np.arange(int(0.006 * rate)) / rate
    shape = np.exp(-xi * wn * tau) * np.sin(wn * np.sqrt(1 - xi**2) * tau)
    slips = np.arange(0.5, 3.5, 0.012)  # a 12 ms period for 3 s
    for s in slips:
        i = int(s * rate)
        mic[i:i + shape.size] += 0.2 * shape
    span = (1.9, 1.925)  # two periods: within what the period may bridge
    whole = detect_slips(mic, rate)
    assert ((whole.times_s >= span[0]) & (whole.times_s <= span[1])).sum() >= 2
    marked = detect_slips(mic, rate, exclude_s=[span])
    inside = (marked.times_s >= span[0]) & (marked.times_s <= span[1])
    assert not inside.any(), marked.times_s[inside]
    assert marked.bursts.n_events.sum() >= whole.bursts.n_events.sum() - 15
    assert (marked.bursts.n_events > 0).all()  # no burst left empty by the span


def test_drop_tracked_in_spans_renumbers_bursts():
    from vag.pipeline.detectors._exclude import drop_tracked_in_spans
    from vag.pipeline.detectors.periodic import TrackedEvents

    tracked = TrackedEvents(times_s=np.array([0.1, 0.2, 1.0, 1.1, 1.2, 2.0, 2.1]),
                            candidate=np.array([0, 1, -1, -1, 2, 3, 4]),
                            burst_ids=np.array([0, 0, 1, 1, 1, 2, 2]),
                            counted_by=("events", "period", "events"))
    left = drop_tracked_in_spans(tracked, [(0.95, 1.25)])  # all of burst 1, inferred or not
    np.testing.assert_array_equal(left.times_s, [0.1, 0.2, 2.0, 2.1])
    np.testing.assert_array_equal(left.candidate, [0, 1, 3, 4])
    np.testing.assert_array_equal(left.burst_ids, [0, 0, 1, 1])
    assert left.counted_by == ("events", "events")
    assert drop_tracked_in_spans(tracked, [(5.0, 6.0)]) is tracked
