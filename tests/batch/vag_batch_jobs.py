"""Jobs for the runner tests, importable by worker processes (conftest puts this folder on
sys.path, which spawned workers inherit).

`summary_job` reads the session for real and writes a complete output folder the way
`vag.pipeline.write_outputs` does (atomically), with the provenance fields the resume
check reads and a fresh ``run_token``; `crash_job` kills its worker process for files
named *crash*; `bug_job` raises an unexpected exception for files named *bug*.

Workers are forked from a fork server started at the first batch: they do not see
environment variables set later, so nothing here reads the environment.
"""

from __future__ import annotations

import json
import os
import uuid
from pathlib import Path

import numpy as np

from vag._atomic import atomic_dir
from vag.batch.discover import file_sha256
from vag.errors import ParameterError
from vag.io import read_session


def summary_job(session_path: Path, output_dir: Path, *, config, pipeline, report) -> Path:
    from vag.pipeline import load_pipeline

    definition = load_pipeline(pipeline)
    applied = definition.apply(config)
    with read_session(session_path) as s:
        mic = s.mic.read()
        subject = s.subject
    crepitus = bool(np.std(mic) > 0.5)
    summary = {
        "subject_id": subject.subject_id, "age_years": subject.age_years, "sex": subject.sex,
        "knee": subject.knee, "group": subject.group, "has_goniometer": True,
        "mic_unit": "V", "n_upward_motions": 3, "n_upward_with_crepitus": 3 * crepitus,
        "crepitus": crepitus, "n_events": int(mic.size), "estimated_bifurcation_deg_s": None,
        "warnings": ["one", "two"], "methods": {"detect": {"method": "x"}},
        "config": applied.to_dict(), "config_sha256": applied.sha256,
        "processing_sha256": definition.processing_sha256(applied),
        "pipeline": definition.name,
        "input": str(session_path), "input_sha256": file_sha256(session_path),
        "vag_version": "test", "created_utc": "2026-01-01T00:00:00Z", "mic_rms": float(
            np.sqrt(np.mean(mic**2))),
        "run_token": uuid.uuid4().hex,  # tells the tests whether the job ran again
    }
    with atomic_dir(output_dir) as tmp:
        (tmp / "summary.json").write_text(json.dumps(summary, sort_keys=True, indent=2))
        for name_ in ("motions.csv", "events.csv"):
            (tmp / name_).write_text("x\n")
        np.savez(tmp / "trace.npz", mic=mic[:10])
        if report:
            (tmp / "report.html").write_text("<html></html>")
    return output_dir


def crash_job(session_path: Path, output_dir: Path, **kwargs) -> Path:
    if "crash" in Path(session_path).name:
        os._exit(7)
    return summary_job(session_path, output_dir, **kwargs)


def bug_job(session_path: Path, output_dir: Path, **kwargs) -> Path:
    name = Path(session_path).name
    if "bug" in name:
        raise RuntimeError("no such\nthing")
    if "bad" in name:
        raise ParameterError("this session is\nbad", path=session_path)
    if "half" in name:  # fails half-way through writing its outputs
        with atomic_dir(output_dir) as tmp:
            (tmp / "summary.json").write_text("{}")
            raise OSError("disk full")
    return summary_job(session_path, output_dir, **kwargs)


def dask_worker_settings() -> dict:
    """In a Dask worker: what `vag.batch.executors.dask_client` set up for it."""
    import dask
    from distributed import get_worker

    return {"profile_enabled": dask.config.get("distributed.worker.profile.enabled"),
            "profiling": "profile" in get_worker().periodic_callbacks,
            "pipeline_loaded": "vag.pipeline.process" in __import__("sys").modules}
