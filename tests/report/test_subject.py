"""The per-subject report: files, figures, tables, escaping, determinism."""

from __future__ import annotations

import io
import json
import re

import matplotlib.image as mpimg
import pytest

import vag._fork
from vag._summary import SessionSummary
from vag.config import load_config
from vag.errors import VagError
from vag.model import ModelParams, critical_angular_velocity_deg_s
from vag.report import write_subject_report
from vag.report.outputs import read_process_outputs
from vag.report.subject import _recorded_config, model_lines, orbit_velocity_mm_s


def _images(html: str) -> list[bytes]:
    import base64

    return [base64.b64decode(m) for m in
            re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)]


@pytest.fixture(scope="module")
def crepitus_report(tmp_path_factory, build_outputs):
    """One report shared by the read-only tests (a subject id that needs escaping)."""
    out = build_outputs(tmp_path_factory.mktemp("report") / "out",
                       subject_id="<script>alert(1)</script>")
    path = write_subject_report(out)
    return out, path, path.read_text()


def test_report_with_crepitus(crepitus_report):
    out, path, html = crepitus_report
    assert path == out / "report.html"
    assert sorted(p.name for p in (out / "figures").iterdir()) == [
        "fig1_session.png", "fig2_burst.png", "fig3_velocity.png"]
    images = _images(html)
    assert len(images) == 3
    for png in images:
        image = mpimg.imread(io.BytesIO(png), format="png")
        assert image.shape[1] <= 1000 and image.std() > 0.01
    # The file's PNG is at the configured 150 dpi: 7 in -> 1050 px.
    file_png = mpimg.imread(out / "figures" / "fig1_session.png")
    assert file_png.shape[1] == 1050
    assert "Crepitus:" in html and "<strong>yes</strong>: 3 of 6 upward motions" in html
    assert "Figure 3. Stick-slip cycles against angular velocity." in html
    assert "9.50 deg/s with ξ = 0.27" in html
    assert "9.10 deg/s (shaded: 95 % interval 7.90 to 10.40 deg/s)" in html
    for heading in ("Subject", "Summary", "Motions", "Provenance", "Configuration"):
        assert f"<h2>{heading}</h2>" in html
    assert "ab" * 32 in html  # input sha256
    assert "<td>stage detect</td><td>envelope</td>" in html


def test_report_is_self_contained(crepitus_report):
    html = crepitus_report[2]
    # No external resource: every src/href is a data: URI or an in-page anchor.
    refs = re.findall(r'(?:src|href)="([^"]*)"', html)
    assert refs and all(r.startswith(("data:", "#")) for r in refs)
    assert "http://" not in html and "https://" not in html
    assert "default-src 'none'" in html
    assert "<style>" in html


def test_subject_id_is_escaped(crepitus_report):
    html = crepitus_report[2]
    assert "<script" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html


def test_report_is_byte_identical_across_runs(outputs_factory):
    out = outputs_factory()
    first = write_subject_report(out).read_bytes()
    figures = (out / "figures" / "fig2_burst.png").read_bytes()
    assert write_subject_report(out).read_bytes() == first
    assert (out / "figures" / "fig2_burst.png").read_bytes() == figures


def test_no_crepitus(outputs_factory):
    out = outputs_factory(kind="no_crepitus")
    html = write_subject_report(out).read_text()
    assert "<strong>no</strong>: 0 of 6 upward motions" in html
    assert "Figure 2. The model&#39;s stick-slip orbit." in html
    assert "no stick-slip burst was detected, so Figure 2 shows the model" in html
    assert "could not be estimated" in html
    assert len(_images(html)) == 3


def test_no_goniometer(outputs_factory):
    out = outputs_factory(kind="no_goniometer")
    html = write_subject_report(out).read_text()
    assert sorted(p.name for p in (out / "figures").iterdir()) == [
        "fig1_session.png", "fig2_burst.png"]
    assert "Figure 3" not in html.replace("Figure 3 (cycles", "")
    assert "Figure 3 (cycles against angular velocity) is not drawn: without a goniometer" in html
    assert "No motions: this session has no goniometer" in html
    assert "2 stick-slip bursts (650 slips) over the whole recording" in html


def test_stale_figure_is_removed(outputs_factory):
    out = outputs_factory(kind="no_goniometer")
    (out / "figures").mkdir()
    (out / "figures" / "fig3_velocity.png").write_bytes(b"old")
    write_subject_report(out)
    assert not (out / "figures" / "fig3_velocity.png").exists()


def test_few_motions(outputs_factory):
    out = outputs_factory(up_velocities_deg_s=(5.0,))
    html = write_subject_report(out).read_text()
    assert "1 of 1 upward motions" in html
    assert len(_images(html)) == 3


def test_model_lines_follow_the_config():
    lines = model_lines(load_config())
    assert lines.critical_deg_s == pytest.approx(9.50, abs=0.01)
    assert lines.critical_mm_s == pytest.approx(5.844, abs=0.002)
    params = ModelParams.from_config(load_config().model)
    assert lines.critical_low_damping_deg_s == pytest.approx(
        critical_angular_velocity_deg_s(params.replace(damping_ratio=0.2025)))
    # More damping, a lower critical velocity.
    assert lines.critical_high_damping_deg_s < lines.critical_deg_s \
        < lines.critical_low_damping_deg_s
    more = model_lines(load_config(overrides=["model.damping_ratio=0.34"]))
    assert more.critical_deg_s < lines.critical_deg_s


def test_explicit_config_changes_the_model_lines(outputs_factory):
    out = outputs_factory()
    config = load_config(overrides=["model.damping_ratio=0.34", "report.dpi=100"])
    html = write_subject_report(out, config=config).read_text()
    assert "ξ = 0.34" in html
    assert "report config sha256" in html
    assert mpimg.imread(out / "figures" / "fig1_session.png").shape[1] == 700


def test_orbit_velocity_is_the_bursts_motion(outputs_factory):
    out = read_process_outputs(outputs_factory())
    lines = model_lines(load_config())
    v, why = orbit_velocity_mm_s(out, lines)
    # The longest burst of the fixture is in the slowest upward motion, 4 deg/s.
    assert v == pytest.approx(4.0 * 3.141592653589793 / 180 * 35.25)
    assert why == "the mean sliding velocity of the motion holding the burst"
    none = read_process_outputs(outputs_factory(kind="no_goniometer"))
    v, why = orbit_velocity_mm_s(none, lines, fallback_fraction=0.5)
    assert v == pytest.approx(0.5 * lines.critical_mm_s)
    assert why == "50 % of the model's critical velocity"


def test_recorded_config_of_another_version(outputs_factory):
    out = outputs_factory()
    summary = json.loads((out / "summary.json").read_text())
    del summary["config"]["report"]["orbit_cycles"]
    summary["config"]["detect"]["retired_key"] = 1
    (out / "summary.json").write_text(json.dumps(summary))
    html = write_subject_report(out).read_text()
    assert "differs in its keys from vag" in html
    config, note = _recorded_config(SessionSummary.from_dict({"config": "nonsense"}))
    assert config == load_config()
    assert note == "summary.json records no configuration; the model lines use the defaults"
    config, note = _recorded_config(SessionSummary.from_dict(
        {"config": {"model": {"damping_ratio": -1.0}}}))
    assert config == load_config() and note.startswith("the configuration recorded in "
                                                       "summary.json is not valid for vag")


def test_damaged_folder_is_one_line(outputs_factory):
    out = outputs_factory()
    (out / "events.csv").write_text("")
    with pytest.raises(VagError, match=r"events.csv: empty file"):
        write_subject_report(out)
    assert not (out / "report.html").exists()


@pytest.mark.skipif(not vag._fork.FORK_OK, reason="forks on Linux only")
@pytest.mark.parametrize("kind", ["crepitus", "no_crepitus", "no_goniometer"])
def test_figures_drawn_side_by_side_are_the_same_bytes(outputs_factory, kind):
    out = outputs_factory(kind=kind)
    pages, pngs = [], []
    for workers in (1, 2, 4):
        pages.append(write_subject_report(out, workers=workers).read_bytes())
        pngs.append({p.name: p.read_bytes() for p in (out / "figures").iterdir()})
    assert pages[0] == pages[1] == pages[2]
    assert pngs[0] == pngs[1] == pngs[2] and len(pngs[0]) >= 2
