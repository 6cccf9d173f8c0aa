"""`process_session`: a session file in, counted stick-slip cycles per motion out.

The orchestrator only sequences the stages: each stage module (calibrate, kinematics,
segment, detect, count, compare, features) has one entry point, ``run(inputs, section) ->
StageResult(result, info)`` (`vag.pipeline._stage`), and the infos are folded into
summary.json's ``methods`` and ``warnings``. Streams are read in chunks, so memory stays
bounded whatever the recording's length; the microphone is read once, its pieces shared
by the detector, the features, the trace and the integrity checks (`_micpass`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from vag import __version__
from vag._hashing import file_sha256
from vag._memory import release_free_heap
from vag._summary import SessionSummary
from vag.config import Config
from vag.errors import ConfigError, VagError
from vag.io import read_session
from vag.io.annotations import read_annotations, streams_sha256
from vag.pipeline import annotations as annotate
from vag.pipeline import (
    calibrate,
    compare,
    count,
    detect,
    features,
    integrity,
    kinematics,
    segment,
)
from vag.pipeline._columns import ColumnTable
from vag.pipeline._micpass import MicPass, SharedReads
from vag.pipeline._stage import StageInfo
from vag.pipeline._tables import events_table, motions_table, session_summary
from vag.pipeline._trace import MicEnvelope, angle_trace, burst_zoom
from vag.pipeline.definitions import PipelineDefinition, load_pipeline

if TYPE_CHECKING:
    import pandas as pd

log = logging.getLogger("vag")


@dataclass(frozen=True)
class ProcessResult:
    """Everything `vag process` writes, in memory.

    Attributes
    ----------
    summary : SessionSummary
        The contents of ``summary.json``.
    motions_table, events_table : ColumnTable
        ``motions.csv`` and ``events.csv``, as written (`write_outputs` needs no pandas).
    trace : dict of str to np.ndarray
        The arrays of ``trace.npz`` (for plots).
    config : Config
        The effective configuration (with the pipeline's params applied).
    """

    summary: SessionSummary
    motions_table: ColumnTable
    events_table: ColumnTable
    trace: dict[str, np.ndarray]
    config: Config

    @cached_property
    def motions(self) -> pd.DataFrame:
        """One row per motion (``motions.csv``), as a pandas DataFrame (made on first use)."""
        return self.motions_table.to_frame()

    @cached_property
    def events(self) -> pd.DataFrame:
        """One row per slip event (``events.csv``), as a pandas DataFrame."""
        return self.events_table.to_frame()


def session_motions(path: str | Path, *, config: Config,
                    pipeline: str | Path | PipelineDefinition = "default") -> segment.Motions:
    """The motions `process_session` numbers in motions.csv (calibrate, kinematics, segment).

    For ``vag annotate --motion N``: the numbering does not depend on the annotations
    (a cut or excluded motion keeps its number). Empty without a goniometer.
    """
    definition = pipeline if isinstance(pipeline, PipelineDefinition) else load_pipeline(pipeline)
    config = definition.apply(config)
    with read_session(path) as session:
        if session.goniometer is None:
            return segment.Motions.empty()
        return _motions(session, config)[2]


def _motions(session: Any, config: Config, *, gaps: Any = None
             ) -> tuple[calibrate.AngleSignal, np.ndarray, segment.Motions,
                        dict[str, StageInfo]]:
    """Stages 1-3 on a session with a goniometer: angle, angular velocity, flagged motions
    (and their infos); `gaps` is fed the raw goniometer (integrity)."""
    angle = calibrate.run(calibrate.CalibrateInputs(
        session.goniometer, session.calibration, config.kinematics.angle_rate_hz,
        raw_consumer=None if gaps is None else gaps.push), config.calibrate)
    omega = kinematics.run(angle.result, config.kinematics)
    motions = segment.run(segment.SegmentInputs(angle.result, omega.result), config.segment)
    infos = {"calibrate": angle.info, "kinematics": omega.info, "segment": motions.info}
    return angle.result, omega.result, motions.result, infos


def process_session(
    path: str | Path, *, config: Config, pipeline: str | Path | PipelineDefinition = "default"
) -> ProcessResult:
    """Run a pipeline on one session file.

    Parameters
    ----------
    path : str or Path
        A vag session file (never modified).
    config : Config
        The configuration (see `vag.config.load_config`).
    pipeline : str, Path or PipelineDefinition
        A shipped pipeline name (``"default"``), a definition file, or a loaded one.

    Returns
    -------
    ProcessResult

    Raises
    ------
    VagError
        For an unreadable session, an invalid pipeline or config, or a goniometer that
        cannot give a knee angle (`CalibrationError`).
    """
    try:
        return _process_session(path, config=config, pipeline=pipeline)
    except VagError as exc:
        if exc.path is not None or isinstance(exc, ConfigError):
            raise  # a config's error is not the session's
        # A stage's error (a flat goniometer, an absurd rate) names the session it came from.
        raise type(exc)(str(exc), path=path) from None


def _process_session(path: str | Path, *, config: Config,
                     pipeline: str | Path | PipelineDefinition) -> ProcessResult:
    definition = pipeline if isinstance(pipeline, PipelineDefinition) else load_pipeline(pipeline)
    config = definition.apply(config)
    definition.check_methods(config)
    methods = definition.methods(config)
    infos: dict[str, StageInfo] = {}  # stage -> what it did; a stage not run has none
    with read_session(path) as session:
        input_sha256 = file_sha256(path)
        annotations = read_annotations(session)  # BAD spans are not counted
        bad_spans = annotations.bad_spans_s()
        mic = session.mic
        exclusion: annotate.MotionExclusion | None = None
        gaps = [integrity.mic_gap_finder(mic.rate, config.integrity,
                                         starting_time=mic.starting_time)]
        # 1-3. Calibrate, kinematics, segment (only with a goniometer).
        if session.goniometer is not None:
            gonio = session.goniometer
            gaps.append(integrity.goniometer_gap_finder(gonio.rate, config.integrity,
                                                        starting_time=gonio.starting_time))
            angle, omega, motions, stage_infos = _motions(session, config, gaps=gaps[1])
            infos.update(stage_infos)
            if bad_spans:  # cut or exclude the motions they overlap
                exclusion = annotate.exclude_motions(
                    motions, annotations, t_s=angle.t_s, angle_deg=angle.angle_deg,
                    angular_velocity_deg_s=omega, sampling_rate=angle.rate_hz,
                    min_duration_s=config.segment.min_duration_s,
                    smoothing_s=config.segment.smoothing_s)
                motions = exclusion.motions
        else:
            angle, omega, motions = None, np.zeros(0), segment.Motions.empty()
        log.info("%s: %d motions; detecting slips", path, len(motions))
        # 4. Detect slip transients, reading the mic in chunks; what the detector reads
        # also feeds the trace envelope, the features (7) and the integrity finders (8).
        feats = (features.run(features.FeaturesInputs(motions, mic), config.features)
                 if methods["features"] is not None else None)
        envelope, clips = MicEnvelope(mic.n_samples), integrity.ClipFinder(
            config.integrity.clip_min_run)
        mic_pass = MicPass(mic, [envelope.push, lambda _, x: gaps[0].push(x),
                                 lambda _, x: clips.push(x)]
                           + ([feats.result.push] if feats is not None else []))
        events = detect.run(detect.DetectInputs(SharedReads(mic, mic_pass), bad_spans),
                            config.detect)
        mic_pass.finish()
        if mic.n_samples >= LONG_SESSION_SAMPLES:  # what detection freed, before the tables
            release_free_heap()
        # 5. Count cycles per motion; crepitus per motion.
        counts = count.run(count.CountInputs(events.result, motions), config.count)
        # 6. Compare with the model.
        compared = compare.run(compare.CompareInputs(
            motions, counts.result.crepitus, events.result, angle, omega, config.model,
            config.count.crepitus_skip_s,
            usable=None if exclusion is None else exclusion.usable,
            estimate=methods["compare"] is not None), config.compare)
        infos.update(detect=events.info, count=counts.info, compare=compared.info)
        # 7. Statistical VAG features per motion.
        if feats is not None:
            infos["features"] = feats.info
        # 8. Integrity: gaps in either stream, streams whose spans or clocks disagree.
        checked = integrity.run(integrity.IntegrityInputs(
            {s.name: (s.starting_time, s.duration_s, s.rate) for s in session.streams},
            tuple(g for finder in gaps for g in finder.result()), clips.fraction()),
            config.integrity).result
        motions = motions.flag_overlapping(checked.gaps, "gap")
        c = compared.result
        motions_out = motions_table(motions, counts.result, c.predicted,
                                    feats.result.columns() if feats is not None else None,
                                    feature_names=features.feature_names(config.features),
                                    radius_mm=config.model.sliding_radius_mm)
        events_out = events_table(events.result, motions)
        counted = motions_out  # the summary counts the motions that are left
        if exclusion is not None:
            counted = motions_out.rows(exclusion.usable)
            motions_out = annotate.mark_motions_table(motions_out, exclusion)
        record, warnings = _fold(infos, methods, has_goniometer=angle is not None)
        summary = session_summary(
            session, motions=counted, events=events.result, critical_deg_s=c.critical_deg_s,
            bifurcation=c.bifurcation, implied=c.implied, slip_stop_deg_s=c.slip_stop_deg_s,
            definition=definition, methods=record, warnings=[*warnings, *checked.warnings],
            config=config, input_path=str(path), input_sha256=input_sha256,
            version=__version__)
        summary = summary.replace(integrity=checked.to_dict())
        if len(annotations):
            summary = _with_annotations(summary, annotations, exclusion, session)
        trace = {**envelope.result(rate=mic.rate, starting_time=mic.starting_time),
                 **burst_zoom(mic, events.result, config.detect), **angle_trace(angle, omega)}
    return ProcessResult(summary, motions_out, events_out, trace, config)


#: A mic stream this long (10 min at 20 kHz) gives its freed heap back after detection:
#: on a 2 h session about 100 MB of the peak the tables and the report then add to
#: (`vag._memory`); on a short one the trim (a few ms) would buy nothing.
LONG_SESSION_SAMPLES = 12_000_000
#: Stages that need the goniometer (recorded as not run without one).
_GONIOMETER_STAGES = ("calibrate", "kinematics", "segment", "compare", "features")
#: Stages whose warnings go into summary.json, in this order (then the integrity stage's).
_WARNING_STAGES = ("calibrate", "detect", "features")


def _fold(infos: dict[str, StageInfo], methods: dict[str, str | None], *,
          has_goniometer: bool) -> tuple[dict[str, Any], list[str]]:
    """summary.json's ``methods`` (per stage its method and parameters, None when it did
    not run) and its ``warnings``, from the stages' infos."""
    warnings = [w for stage in _WARNING_STAGES if stage in infos for w in infos[stage].warnings]
    not_run: tuple[str, ...] = ()
    if not has_goniometer:  # detection and counting ran, over the whole recording
        not_run = _GONIOMETER_STAGES
        warnings.insert(0, "no goniometer: calibrate, kinematics, segment, the per-motion "
                        "model comparison and the features could not run; slips were "
                        "detected over the whole recording")
    record = {stage: None if method is None or stage in not_run else infos[stage].record()
              for stage, method in methods.items()}
    return record, warnings


def _with_annotations(summary: SessionSummary, annotations: Any,
                      exclusion: annotate.MotionExclusion | None,
                      session: Any) -> SessionSummary:
    """What the annotations did, in summary.json, with their hash and the streams' hash.

    A subject whose every upward motion was excluded has no usable motion: crepitus is
    unknown (null), not absent.
    """
    summary = summary.replace(annotations=annotate.summary_record(annotations, exclusion),
                              annotations_sha256=annotations.sha256(),
                              streams_sha256=streams_sha256(session))
    if exclusion is None:
        return summary
    up = exclusion.motions.is_up
    if up.any() and not (up & exclusion.usable).any():
        summary = summary.replace(
            crepitus=None, bifurcation_method="not estimable: no usable motion",
            warnings=(*summary.warnings,
                      f"annotations: every upward motion ({int(up.sum())}) overlaps a BAD "
                      "span and was excluded: no usable motion (crepitus unknown, not absent)"))
    return summary
