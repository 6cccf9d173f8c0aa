"""Pipeline definitions: shipped names, files, and every validation error."""

import pytest

from vag.config import load_config
from vag.errors import ConfigError
from vag.pipeline.definitions import STAGES, available_pipelines, load_pipeline


def test_shipped_pipelines():
    assert {"default", "counts"} <= set(available_pipelines())
    d = load_pipeline("default")
    assert d.name == "default" and list(d.stages) == list(STAGES)
    assert all(s.enabled for s in d.stages.values())
    methods = d.methods(load_config())
    assert methods == {"calibrate": "linear", "kinematics": "savgol", "segment": "hysteresis",
                       "detect": "envelope", "count": "cycles", "compare": "logistic",
                       "features": "baczkowicz"}
    counts = load_pipeline("counts").methods(load_config())
    assert counts["compare"] is None and counts["features"] is None


def write(tmp_path, text):
    p = tmp_path / "mine.toml"
    p.write_text(text)
    return p


def test_file_with_params_changes_the_effective_config(tmp_path):
    p = write(tmp_path, 'name = "lab"\n[stages.features]\nparams = { vms_window_s = 0.01 }\n'
              '[stages.detect]\nmethod = "matched"\n')
    d = load_pipeline(p)
    assert d.name == "lab" and d.source == str(p)
    cfg = d.apply(load_config())
    assert cfg.features.vms_window_s == 0.01
    assert cfg.detect.method == "matched"
    assert cfg.sha256 != load_config().sha256
    assert d.methods(cfg)["detect"] == "matched"


def test_processing_hash_follows_what_shapes_the_outputs(tmp_path, monkeypatch):
    import vag

    cfg = load_config()
    base = write(tmp_path, 'name = "mine"\n')
    h = load_pipeline(base).processing_sha256(cfg)
    assert h == load_pipeline("default").processing_sha256(cfg)  # same stages, same methods
    # Not the cohort's or the simulator's settings.
    assert load_pipeline(base).processing_sha256(
        cfg.replace("cohort", age_bins=[18, 50, 100]).replace("simulate", seed=7)) == h
    # Any stage parameter (here through the definition's params), method or enabled flag.
    changed = {
        "params": '[stages.count]\nparams = { crepitus_min_cycles = 7 }\n',
        "method": '[stages.detect]\nmethod = "matched"\n',
        "disabled": '[stages.features]\nenabled = false\n',
        "disabled compare": '[stages.compare]\nenabled = false\n',
    }
    hashes = {h}
    for text in changed.values():
        d = load_pipeline(write(tmp_path, 'name = "mine"\n' + text))
        hashes.add(d.processing_sha256(d.apply(cfg)))
    assert len(hashes) == 1 + len(changed)
    assert load_pipeline(base).processing_sha256(cfg.replace("report", dpi=100)) != h
    # And the version of vag that processes.
    monkeypatch.setattr(vag, "__version__", "99.0")
    assert load_pipeline(base).processing_sha256(cfg) != h


@pytest.mark.parametrize(("text", "match"), [
    ("[stages.smooth]\nmethod = 'x'\n", "unknown stage 'smooth' \\(known: calibrate, kinematics, "
     "segment, detect, count, compare, features\\)"),
    ("[stages.features]\nmethod = 'mfcc'\n", "\\[stages.features\\] unknown method 'mfcc' "
     "\\(known: baczkowicz\\)"),
    ("[stages.detect]\nmethod = 'wavelet'\n",
     "unknown method 'wavelet' \\(known: envelope, matched"),
    ("[stages.segment]\nenabled = false\n", "\\[stages.segment\\] is required and cannot be "
     "disabled \\(optional stages: compare, features\\)"),
    ("[stages.compare]\nenabled = 'no'\n", "enabled must be true or false"),
    ("[stages.compare]\nspeed = 1\n", "unknown key 'speed' \\(known: method, enabled, params\\)"),
    ("title = 'x'\n", "unknown key 'title' \\(known: name, description, stages\\)"),
    ("stages = 3\n", "'stages' must be a table"),
    ("[stages]\ncount = 3\n", "\\[stages.count\\] must be a table"),
    ("[stages.count]\nparams = 3\n", "params must be a table of config keys"),
    ("[stages\n", "not a valid pipeline definition"),
])
def test_invalid_files(tmp_path, text, match):
    with pytest.raises(ConfigError, match=match):
        load_pipeline(write(tmp_path, text))


def test_bad_params_are_reported_with_the_file(tmp_path):
    p = write(tmp_path, "[stages.features]\nparams = { window = 3 }\n")
    with pytest.raises(ConfigError, match=r"mine.toml: \[stages.features\] params: .*unknown key "
                       r"features.window"):
        load_pipeline(p).apply(load_config())


def test_unknown_name_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="unknown pipeline 'fast' \\(known: counts, default"):
        load_pipeline("fast")
    with pytest.raises(ConfigError, match="pipeline definition file not found"):
        load_pipeline(tmp_path / "none.toml")
