"""`vag report OUTDIR`."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from vag.cli.main import app

runner = CliRunner()


def test_report_command(outputs_factory):
    out = outputs_factory()
    result = runner.invoke(app, ["report", str(out)])
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"wrote {out / 'report.html'} (3 figures in ")
    assert (out / "report.html").is_file()


def test_report_json(outputs_factory):
    out = outputs_factory(kind="no_goniometer")
    result = runner.invoke(app, ["report", str(out), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["report"] == str(out / "report.html")
    assert [p.rsplit("/", 1)[1] for p in data["figures"]] == ["fig1_session.png",
                                                              "fig2_burst.png"]


def test_report_with_overrides(outputs_factory):
    out = outputs_factory()
    result = runner.invoke(app, ["report", str(out), "--set", "model.damping_ratio=0.34"])
    assert result.exit_code == 0, result.output
    assert "ξ = 0.34" in (out / "report.html").read_text()


def test_report_errors_are_one_line(outputs_factory, tmp_path):
    result = runner.invoke(app, ["report", str(tmp_path / "missing")])
    assert result.exit_code == 1
    assert result.output.strip().endswith("missing: no such folder (expected a `vag process` "
                                          "output folder)")
    (tmp_path / "file.txt").write_text("x")
    result = runner.invoke(app, ["report", str(tmp_path / "file.txt")])
    assert result.exit_code == 1
    assert result.output.strip().endswith("file.txt: not a folder (expected a `vag process` "
                                          "output folder)")
    out = outputs_factory()
    (out / "summary.json").write_text("{")
    result = runner.invoke(app, ["report", str(out)])
    assert result.exit_code == 1
    assert "summary.json: not valid JSON" in result.output
    assert len(result.output.strip().splitlines()) == 1
    result = runner.invoke(app, ["report", str(outputs_factory()), "--set", "report.dpi=10"])
    assert result.exit_code == 1
    assert "key report.dpi = 10" in result.output


def test_set_changes_the_recorded_config(outputs_factory, tmp_path):
    out = outputs_factory()
    summary = json.loads((out / "summary.json").read_text())
    summary["config"]["count"]["crepitus_min_cycles"] = 7
    (out / "summary.json").write_text(json.dumps(summary))
    result = runner.invoke(app, ["report", str(out), "--set", "model.damping_ratio=0.34"])
    assert result.exit_code == 0, result.output
    html = (out / "report.html").read_text()
    assert "ξ = 0.34" in html and "lasting stick-slip (at least 7 cycles later than 0.5 s" in html
    # --config starts from the defaults instead.
    user = tmp_path / "user.toml"
    user.write_text("[model]\ndamping_ratio = 0.3\n")
    result = runner.invoke(app, ["report", str(out), "--config", str(user)])
    assert result.exit_code == 0, result.output
    html = (out / "report.html").read_text()
    # The counts were made with 7 (the processing's [count]): the text quotes 7, not the
    # defaults' 5, and says that [count] cannot change here.
    assert "ξ = 0.3," in html and "lasting stick-slip (at least 7 cycles later than 0.5 s" in html
    assert "not applied, as a report only redraws" in html
    assert "count.crepitus_min_cycles = 5 (processed with 7)" in html


def test_bad_overrides(outputs_factory):
    out = outputs_factory()
    for text, message in (("nosec.a=1", "--set: unknown section [nosec] (known: model,"),
                          ("report.nokey=1", "--set report.nokey: unknown key report.nokey "
                           "(known in [report]: dpi,")):
        result = runner.invoke(app, ["report", str(out), "--set", text])
        assert result.exit_code == 1
        assert message in result.output
