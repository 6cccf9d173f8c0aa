"""The result tables of `process_session`: motions, events and the summary (the contract)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from vag._json import jsonable
from vag._summary import SessionSummary
from vag.config import Config
from vag.io import Session
from vag.pipeline._columns import ColumnTable
from vag.pipeline.compare import BifurcationEstimate
from vag.pipeline.count import event_motions, recording_crepitus
from vag.pipeline.definitions import PipelineDefinition
from vag.pipeline.kinematics import sliding_velocity_mm_s
from vag.pipeline.segment import Motions

#: motions.csv columns before the features, in order.
BASE_MOTION_COLUMNS = (
    "motion", "direction", "t_start_s", "t_end_s", "duration_s", "angle_start_deg",
    "angle_end_deg", "mean_angular_velocity_deg_s", "velocity_cv",
    "mean_sliding_velocity_mm_s", "n_cycles", "crepitus", "predicted_stick_slip",
    "agreement", "flags")
#: events.csv columns, in order.
EVENT_COLUMNS = ("event", "time_s", "amplitude", "motion", "burst", "inferred")


def __getattr__(name: str) -> Any:
    if name == "MOTION_COLUMNS":  # with the shipped feature bands (other bands give the
        # band powers other names: `vag.pipeline.features.feature_names`)
        from vag.pipeline.features import FEATURE_NAMES

        return (*BASE_MOTION_COLUMNS, *FEATURE_NAMES)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def motion_of_events(times_s: np.ndarray, motions: Motions) -> np.ndarray:
    """1-based motion number of each event time (0 when it lies in no motion)."""
    return event_motions(times_s, motions) + 1


def motions_table(motions: Motions, counts: Any, predicted: np.ndarray,
                  feats: dict[str, np.ndarray] | None, *, radius_mm: float,
                  feature_names: Sequence[str]) -> ColumnTable:
    """The motions.csv table (`BASE_MOTION_COLUMNS`, then `feature_names`).

    `feats` holds one array per feature name (`MotionsFeatures.columns`), or is None
    when the features did not run (their columns are then empty).
    """
    n = len(motions)
    crepitus = np.asarray(getattr(counts, "crepitus", np.zeros(n, bool)), dtype=bool)[:n]
    n_cycles = np.asarray(getattr(counts, "n_cycles", np.zeros(n, int)), dtype=int)[:n]
    columns = {
        "motion": np.arange(1, n + 1),
        "direction": motions.direction.astype(str),
        "t_start_s": motions.start_s,
        "t_end_s": motions.end_s,
        "duration_s": motions.duration_s,
        "angle_start_deg": motions.angle_start_deg,
        "angle_end_deg": motions.angle_end_deg,
        "mean_angular_velocity_deg_s": motions.mean_angular_velocity_deg_s,
        "velocity_cv": motions.velocity_cv,
        "mean_sliding_velocity_mm_s": sliding_velocity_mm_s(
            motions.mean_angular_velocity_deg_s, radius_mm=radius_mm),
        "n_cycles": n_cycles,
        "crepitus": crepitus,
        "predicted_stick_slip": np.asarray(predicted, dtype=bool),
        "agreement": crepitus == np.asarray(predicted, dtype=bool),
        "flags": [";".join(f) for f in motions.flags] if n else [],
    }
    for name in feature_names:
        columns[name] = (np.asarray(feats[name], dtype=float) if feats is not None and n
                         else np.full(n, np.nan))
    if hasattr(counts, "n_lasting_cycles"):  # cycles after the motion's start transient
        columns["n_lasting_cycles"] = np.asarray(counts.n_lasting_cycles, dtype=int)[:n]
    return ColumnTable(columns)


def events_table(events: Any, motions: Motions) -> ColumnTable:
    """The events.csv table (columns `EVENT_COLUMNS`); empty cells are missing values."""
    times = np.asarray(events.times_s, dtype=float)
    motion = motion_of_events(times, motions)
    burst = np.asarray(events.burst_ids, dtype=int)
    return ColumnTable({
        "event": np.arange(1, times.size + 1),
        "time_s": times,
        "amplitude": np.asarray(events.amplitudes, dtype=float),
        "motion": np.asarray(motion, dtype=np.int64),
        "burst": np.asarray(burst + 1, dtype=np.int64),
        # a slip the burst's period puts where nothing was detected (docs/detection.md)
        "inferred": np.asarray(getattr(events, "inferred", np.zeros(times.size, dtype=bool)),
                               dtype=bool),
    }, missing={"motion": ~(motion > 0), "burst": ~(burst >= 0)})


def _n_counted_by(events: Any, kind: str) -> int:
    """Bursts counted by `kind` ("events", "period", "periodicity")."""
    return sum(1 for k in (getattr(events.bursts, "counted_by", None) or ()) if k == kind)


def session_summary(
    session: Session, *, motions: ColumnTable, events: Any, critical_deg_s: float,
    bifurcation: BifurcationEstimate | None, implied: float | None,
    definition: PipelineDefinition, methods: dict[str, Any], warnings: list[str],
    config: Config, input_path: str, input_sha256: str, version: str,
    slip_stop_deg_s: float | None = None,
) -> SessionSummary:
    """The summary.json contents (every key of the contract but the annotations').

    `motions` are the counted motions (not those excluded by annotations), as
    `motions_table` made them.
    """
    from datetime import UTC, datetime

    subject = session.subject
    direction = np.asarray(motions["direction"])
    up, down = motions.rows(direction == "up"), motions.rows(direction == "down")
    bursts_n = np.asarray(events.bursts.n_events)
    if session.has_goniometer:
        crepitus = bool(up["crepitus"].any())
    else:  # no motions: crepitus from the bursts over the whole recording
        crepitus = recording_crepitus(events, min_cycles=config.count.crepitus_min_cycles)
    b = bifurcation
    return SessionSummary.from_dict({
        "subject_id": subject.subject_id,
        "age_years": jsonable(subject.age_years),
        "sex": subject.sex,
        "knee": subject.knee,
        "group": subject.group,
        "has_goniometer": session.has_goniometer,
        "mic_unit": session.mic.unit,
        "mic_rate_hz": session.mic.rate,
        "duration_s": session.duration_s,
        "n_upward_motions": len(up),
        "n_upward_with_crepitus": int(up["crepitus"].sum()),
        "n_downward_motions": len(down),
        "n_downward_with_crepitus": int(down["crepitus"].sum()),
        "n_cycles_upward": int(up["n_cycles"].sum()),
        "n_cycles_downward": int(down["n_cycles"].sum()),
        "crepitus": crepitus,
        "n_events": int(np.asarray(events.times_s).size),
        "n_bursts": int(bursts_n.size),
        # how the bursts were counted (docs/detection.md, step 6) and the slips inferred
        "n_bursts_counted_by_period": _n_counted_by(events, "period"),
        "n_bursts_counted_by_periodicity": _n_counted_by(events, "periodicity"),
        "n_inferred_slips": int(np.sum(getattr(events, "inferred", np.zeros(0, dtype=bool)))),
        "critical_angular_velocity_deg_s": jsonable(critical_deg_s),
        "critical_sliding_velocity_mm_s": jsonable(sliding_velocity_mm_s(
            critical_deg_s, radius_mm=config.model.sliding_radius_mm)),
        "estimated_bifurcation_deg_s": jsonable(b.estimate_deg_s) if b else None,
        "estimated_bifurcation_ci_low_deg_s": jsonable(b.ci_low_deg_s) if b else None,
        "estimated_bifurcation_ci_high_deg_s": jsonable(b.ci_high_deg_s) if b else None,
        "bifurcation_method": b.method if b else "not estimable: no motions"
        if not len(motions) else "not run",
        # the speed at which the slips stop (speed at each slip, not the motions' means)
        "slip_stop_velocity_deg_s": jsonable(slip_stop_deg_s),
        "implied_parameter": config.compare.infer_parameter,
        "implied_parameter_value": jsonable(implied),
        "agreement_fraction": jsonable(np.mean(motions["agreement"])) if len(motions) else None,
        "pipeline": definition.name,
        "methods": methods,
        "warnings": list(warnings),
        "vag_version": version,
        "config": config.to_dict(),
        "config_sha256": config.sha256,
        "processing_sha256": definition.processing_sha256(config),
        "input": input_path,
        "input_sha256": input_sha256,
        "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "integrity": None,  # set by the integrity stage (process_session)
    })
