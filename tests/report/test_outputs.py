"""Reading a `vag process` output folder: every damaged file is one line naming it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vag.errors import VagError
from vag.report import read_process_outputs


def test_reads_the_contract(outputs_factory):
    out = read_process_outputs(outputs_factory())
    assert out.summary["subject_id"] == "S01"
    assert list(out.motions.columns[:3]) == ["motion", "direction", "t_start_s"]
    assert out.motions["crepitus"].dtype == bool
    assert len(out.upward) == 6
    assert out.motions["flags"].tolist()[:2] == ["short;uneven", "short;uneven"]
    assert out.trace["t_mic_s"].size == 4000


def test_no_goniometer_has_no_motions(outputs_factory):
    out = read_process_outputs(outputs_factory(kind="no_goniometer"))
    assert len(out.motions) == 0 and len(out.upward) == 0
    assert out.trace["t_angle_s"].size == 0
    assert out.motions["t_start_s"].dtype == float


def test_not_a_folder(tmp_path):
    with pytest.raises(VagError, match=r"nothing: no such folder \(expected a `vag process`"):
        read_process_outputs(tmp_path / "nothing")
    (tmp_path / "file").write_text("x")
    with pytest.raises(VagError, match=r"file: not a folder \(expected a `vag process`"):
        read_process_outputs(tmp_path / "file")


def test_batch_folder_points_to_vag_cohort(tmp_path):
    (tmp_path / "cohort.csv").write_text("subject_id\n")
    with pytest.raises(VagError, match="`vag batch` output folder; its cohort report is made"):
        read_process_outputs(tmp_path)


@pytest.mark.parametrize("name", ["summary.json", "motions.csv", "events.csv", "trace.npz"])
def test_missing_file(outputs_factory, name):
    out = outputs_factory()
    (out / name).unlink()
    with pytest.raises(VagError, match=rf"{name}: missing \(is this a `vag process` output"):
        read_process_outputs(out)


@pytest.mark.parametrize(("text", "message"), [
    ("{not json", "summary.json: not valid JSON: Expecting property name"),
    ("[1, 2]", "summary.json: not a JSON object"),
    ('{"subject_id": "x"}', "summary.json: missing key 'has_goniometer'"),
    (b"\xff\xfe\x00", "summary.json: cannot read: 'utf-8' codec"),
])
def test_bad_summary(outputs_factory, text, message):
    out = outputs_factory()
    path = out / "summary.json"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(VagError, match=message):
        read_process_outputs(out)


@pytest.mark.parametrize(("name", "text", "message"), [
    ("motions.csv", "", "motions.csv: empty file \\(not even a header line\\)"),
    ("motions.csv", "motion,direction\n1,up\n",
     "motions.csv: missing columns t_start_s, t_end_s, mean_angular_velocity_deg_s"),
    ("events.csv", "event,time_s\n1,0.5\n", "events.csv: missing column burst$"),
    ("events.csv", "event,time_s,burst\n1,soon,1\n", "events.csv: column time_s is not numeric"),
    ("events.csv", 'a,b\n"1,2\n', "events.csv: not a readable CSV table"),
])
def test_bad_tables(outputs_factory, name, text, message):
    out = outputs_factory()
    (out / name).write_text(text)
    with pytest.raises(VagError, match=message):
        read_process_outputs(out)


def test_bad_boolean(outputs_factory):
    out = outputs_factory()
    path = out / "motions.csv"
    path.write_text(path.read_text().replace(",true,", ",maybe,", 1))
    with pytest.raises(VagError, match=r"motions.csv: column crepitus holds 'maybe'; expected "
                       r"true or false"):
        read_process_outputs(out)


def test_corrupt_trace(outputs_factory):
    out = outputs_factory()
    (out / "trace.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(VagError, match=r"trace.npz: not a readable \.npz archive"):
        read_process_outputs(out)


def _rewrite_trace(out, **changes):
    with np.load(out / "trace.npz") as npz:
        arrays = dict(npz)
    arrays.update(changes)
    for name, value in changes.items():
        if value is None:
            del arrays[name]
    np.savez(out / "trace.npz", **arrays)


@pytest.mark.parametrize(("changes", "message"), [
    ({"zoom_dmic": None}, "trace.npz: missing array 'zoom_dmic'"),
    ({"mic_max": np.zeros(3)}, r"trace.npz: arrays of unequal length \(t_mic_s 4000, "
     r"mic_min 4000, mic_max 3\)"),
    ({"angle_deg": np.zeros((2, 2))}, "trace.npz: array 'angle_deg' is not a 1-D numeric"),
    ({"t_angle_s": np.array(["a"])}, "trace.npz: array 't_angle_s' is not a 1-D numeric"),
])
def test_bad_trace_arrays(outputs_factory, changes, message):
    out = outputs_factory()
    _rewrite_trace(out, **changes)
    with pytest.raises(VagError, match=message):
        read_process_outputs(out)


def test_summary_is_read_as_written(outputs_factory):
    out = outputs_factory()
    written = json.loads((out / "summary.json").read_text())
    assert read_process_outputs(out).summary == written
