"""The per-subject report: `write_subject_report(out_dir)` on a `vag process` output."""

from __future__ import annotations

import contextlib
import gc
import math
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from vag import __version__
from vag._atomic import write_bytes, write_text
from vag._fork import run_tasks
from vag._json import finite_or_none as _number  # None for null, NaN or not a number
from vag._summary import SessionSummary
from vag.config import Config, load_config, with_overrides
from vag.pipeline._columns import ColumnTable
from vag.report import audio, captions
from vag.report.figures import plot_burst, plot_session, plot_velocity
from vag.report.html import (
    RenderedFigure,
    Table,
    column_table,
    config_table,
    flatten,
    fmt,
    key_value_table,
    render,
    render_figure,
)
from vag.report.orbit import ModelOrbit, model_orbit
from vag.report.outputs import ProcessOutputs, excluded, read_process_outputs

REPORT_FILE = "report.html"
FIGURES_DIR = "figures"
#: The subject report's figures, by file stem.
FIGURE_KEYS = ("fig1_session", "fig2_burst", "fig3_velocity")

#: Columns of the motions table, with their headers as (name, unit). "mean |ω|" holds a
#: no-break space and word joiners: a browser may break a line after a "|", even before a
#: no-break space.
MOTION_HEADERS = {
    "motion": ("motion", ""), "direction": ("direction", ""), "t_start_s": ("start", "s"),
    "t_end_s": ("end", "s"), "duration_s": ("duration", "s"),
    "angle_start_deg": ("from", "deg"), "angle_end_deg": ("to", "deg"),
    "mean_angular_velocity_deg_s": ("mean\u00a0|\u2060ω\u2060|", "deg/s"),
    "mean_sliding_velocity_mm_s": ("sliding", "mm/s"), "velocity_cv": ("velocity CV", ""),
    "n_cycles": ("cycles", ""), "n_lasting_cycles": ("lasting cycles", ""),
    "crepitus": ("crepitus", ""), "predicted_stick_slip": ("model predicts", ""),
    "agreement": ("agrees", ""), "flags": ("flags", ""),
    "annotation": ("BAD annotation", ""),
}
#: Headers of the features stage's columns; the unit "u" stands for the microphone's unit.
#: The band powers are labelled by `power_label`. The features table holds these and any
#: other column of motions.csv, in its order, so a new column is never hidden.
FEATURE_HEADERS = {
    "vms": ("VMS", "u²"), "r4": ("R4", "u"), "rms": ("RMS", "u"),
    "spectral_centroid_hz": ("centroid", "Hz"),
}
_POWER_COLUMN = re.compile(r"power_(\d+(?:\.\d+)?)_(\d+(?:\.\d+)?)_hz")

#: Summary keys that have their own row (in any table); the other scalars are appended
#: to the summary table with a label made from the key, so a field added to summary.json
#: is never hidden.
_SHOWN_ELSEWHERE = {
    "subject_id", "age_years", "sex", "knee", "group", "has_goniometer", "mic_unit",
    "mic_rate_hz", "duration_s", "crepitus", "n_upward_motions", "n_upward_with_crepitus",
    "n_downward_motions", "n_downward_with_crepitus", "n_cycles_upward",
    "n_cycles_downward", "n_events", "n_bursts", "critical_angular_velocity_deg_s",
    "critical_sliding_velocity_mm_s", "agreement_fraction", "estimated_bifurcation_deg_s",
    "estimated_bifurcation_ci_low_deg_s", "estimated_bifurcation_ci_high_deg_s",
    "bifurcation_method", "implied_parameter", "implied_parameter_value", "vag_version",
    "slip_stop_velocity_deg_s",
    "created_utc", "input", "input_sha256", "config_sha256", "processing_sha256",
    "pipeline", "methods", "warnings", "config",
}
#: Unit suffixes of summary keys, longest first, with the unit as printed.
_KEY_UNITS = (("_deg_s", "deg/s"), ("_mm_s", "mm/s"), ("_years", "years"), ("_deg", "deg"),
              ("_hz", "Hz"), ("_ms", "ms"), ("_mm", "mm"), ("_s", "s"))
_PARAMETER_NAMES = {"damping_ratio": "damping ratio ξ",
                    "friction_difference": "friction difference μs − μd"}


@dataclass(frozen=True)
class ModelLines:
    """The model's numbers that the figures and captions quote."""

    damping_ratio: float
    sliding_radius_mm: float
    critical_deg_s: float
    critical_mm_s: float
    critical_low_damping_deg_s: float
    critical_high_damping_deg_s: float


def write_subject_report(out_dir: str | Path, *, config: Config | None = None,
                         overrides: Sequence[str] = (), workers: int = 1) -> Path:
    """Write ``report.html`` and ``figures/*.png`` into a `vag process` output folder.

    Parameters
    ----------
    out_dir : str or Path
        The folder with ``summary.json``, ``motions.csv``, ``events.csv``, ``trace.npz``.
    config : Config, optional
        The configuration of the ``[model]`` and ``[report]`` sections; by default the
        effective configuration recorded in ``summary.json`` (the one the session was
        processed with). The model's numbers (critical velocities, each motion's
        prediction and agreement, the implied parameter) are recomputed for it; what the
        other sections change (detection, counts, crepitus, the bifurcation estimate) is
        shown as processed, and a note names each such key that differs.
    overrides : sequence of str
        ``section.key=value`` changes applied on top (of `config`, or of the recorded
        configuration), e.g. ``["model.damping_ratio=0.34"]``.
    workers : int
        More than 1: the figures and the audio players are made in that many processes
        at once, this one and forked copies of it (`vag._fork`; on Linux), the same bytes
        as with 1; with two, in about half the time. The CLI passes the number of CPUs;
        `vag batch`, whose sessions run in parallel already, passes 1.

    Returns
    -------
    Path
        The written ``report.html``.

    Raises
    ------
    VagError
        When a file of `out_dir` is missing or damaged (the message names it).
    ConfigError
        For an override that names an unknown key or a value out of range.
    """
    with _collector_paused():
        return _write_subject_report(out_dir, config=config, overrides=overrides,
                                     workers=workers)


def preload() -> None:
    """Import what `write_subject_report` imports only when it first draws (matplotlib's
    Agg canvas, the model's orbit), for a process that gets ready before its data is."""
    import matplotlib.backends.backend_agg  # noqa: F401
    from PIL import Image  # noqa: F401

    from vag.model import ModelParams, critical_velocity_m_s, simulate_exact  # noqa: F401


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off while a report is built, as it was after.

    Drawing the figures allocates ~10^5 small objects (ticks, texts, paths, transforms),
    which trigger ~800 collections, full ones included: ~5 % of the report's time. Their
    cycles (a figure and its canvas) are collected at the next collection after it.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def _write_subject_report(out_dir: str | Path, *, config: Config | None,
                          overrides: Sequence[str], workers: int) -> Path:
    outputs = read_process_outputs(out_dir)
    notes: list[str] = [str(w) for w in outputs.summary.warnings]
    processing, note = _recorded_config(outputs.summary)
    if config is None:
        config = processing
        if note:
            notes.append(note)
    config = with_overrides(config, overrides)
    differ = _differences(processing, config)
    # The counts and the crepitus verdicts are as processed: quote the rule they used.
    config = config.replace("count", **processing.count.model_dump())
    lines = model_lines(config)
    outputs, changes = with_model(outputs, config, lines)
    notes += _config_notes(differ, changes)
    drawings = _figures(outputs, config, lines, notes)

    def players() -> tuple[list[dict[str, Any]], list[str]]:
        heard: list[str] = []  # the players' notes, after the figures' as before
        return audio.players(outputs, config, heard), heard
    # The players (they read the session file) stay here: dealt in turn to two processes,
    # this one makes them and Figure 2, a child Figures 1 and 3 (docs/reports.md).
    (listen, heard), *figures = run_tasks([players, *drawings], workers=workers)
    notes += heard
    page = render("subject.html", **_context(outputs, config, lines, figures, notes,
                                             changed_keys=[k for k, _, _ in differ]),
                  players=listen, audio_rate=audio.AUDIO_RATE_HZ, model_s=audio.MODEL_MAX_S,
                  band=f"{config.detect.band_low_hz:g}-{config.detect.band_high_hz:g} Hz")
    figures_dir = outputs.out_dir / FIGURES_DIR
    for fig in figures:
        write_bytes(figures_dir / fig.file_name, fig.png)
    # A figure of an earlier build that this one does not draw would contradict it.
    for key in set(FIGURE_KEYS) - {fig.key for fig in figures}:
        (figures_dir / f"{key}.png").unlink(missing_ok=True)
    path = outputs.out_dir / REPORT_FILE
    write_text(path, page)
    return path


def model_lines(config: Config) -> ModelLines:
    """The critical velocities of the model for `config`, and with xi × 0.75 and × 1.25."""
    from vag.model import ModelParams, critical_angular_velocity_deg_s, critical_velocity_m_s

    params = ModelParams.from_config(config.model)
    xi = params.damping_ratio
    return ModelLines(
        damping_ratio=xi,
        sliding_radius_mm=params.sliding_radius_mm,
        critical_deg_s=critical_angular_velocity_deg_s(params),
        critical_mm_s=critical_velocity_m_s(params) * 1e3,
        critical_low_damping_deg_s=critical_angular_velocity_deg_s(
            params.replace(damping_ratio=0.75 * xi)),
        critical_high_damping_deg_s=critical_angular_velocity_deg_s(
            params.replace(damping_ratio=1.25 * xi)),
    )


def with_model(outputs: ProcessOutputs, config: Config,
               lines: ModelLines) -> tuple[ProcessOutputs, list[str]]:
    """`outputs` with the model's numbers recomputed for `config`, and what that changed.

    The critical velocities, each motion's ``predicted_stick_slip`` (mean angular velocity
    below the critical one, as the compare stage decides) and ``agreement`` (with the
    measured crepitus), ``agreement_fraction`` and ``implied_parameter_value``, so the
    tables agree with the figures whatever the report's ``[model]`` is.

    Returns
    -------
    ProcessOutputs
        A copy; `outputs` is not changed.
    list of str
        Each recomputed number that differs from the processing's, e.g. ``"critical
        angular velocity 5.07 deg/s (processing: 9.50 deg/s)"``; empty when none does.
    """
    from vag.pipeline.compare import IMPLIED_PARAMETERS, implied_parameter, predict_stick_slip

    s, motions = outputs.summary, outputs.motions_table
    changes = []  # compared as printed: a difference that does not show is no news
    recorded = _fixed(s.critical_angular_velocity_deg_s, 2, " deg/s")
    if recorded != _fixed(lines.critical_deg_s, 2, " deg/s"):
        changes.append(f"critical angular velocity {lines.critical_deg_s:.2f} deg/s "
                       f"(processing: {recorded})")
    predicted = predict_stick_slip(np.asarray(motions["mean_angular_velocity_deg_s"],
                                              dtype=float),
                                   critical_deg_s=lines.critical_deg_s)
    kept = ~excluded(motions)  # excluded motions have no prediction
    if "predicted_stick_slip" in motions and kept.any():
        n = int((np.asarray(motions["predicted_stick_slip"], dtype=bool)
                 != predicted)[kept].sum())
        if n:
            changes.append(f"the prediction changed for {n} of {int(kept.sum())} motions")
    agreement = np.asarray(motions["crepitus"], dtype=bool) == predicted
    new = {"critical_angular_velocity_deg_s": lines.critical_deg_s,
           "critical_sliding_velocity_mm_s": lines.critical_mm_s,
           "agreement_fraction": float(agreement[kept].mean()) if kept.any() else None}
    if not kept.all():
        predicted, agreement = (np.array([v if k else None for v, k in
                                          zip(x.tolist(), kept.tolist(), strict=True)],
                                         dtype=object) for x in (predicted, agreement))
    motions = motions.with_columns({"predicted_stick_slip": predicted,
                                    "agreement": agreement})
    estimate, parameter = _number(s.estimated_bifurcation_deg_s), s.implied_parameter
    if estimate is not None and parameter in IMPLIED_PARAMETERS:
        value = implied_parameter(estimate, config.model, parameter=parameter)
        old = _fixed(s.implied_parameter_value, 3)
        if old != _fixed(value, 3):
            changes.append(f"implied {_PARAMETER_NAMES[parameter]} {_fixed(value, 3)} "
                           f"(processing: {old})")
        new["implied_parameter_value"] = value
    return replace(outputs, summary=s.replace(**new), motions_table=motions), changes


def _differences(processing: Config, config: Config) -> list[tuple[str, Any, Any]]:
    """(dotted key, report's value, processing's value) of each key that differs."""
    before = dict(flatten(processing.to_dict()))
    return [(k, v, before.get(k)) for k, v in flatten(config.to_dict()) if before.get(k) != v]


def _config_notes(differ: list[tuple[str, Any, Any]], changes: list[str]) -> list[str]:
    """Notes on how the report's configuration differs from the processing's (`differ`),
    and on the model's numbers that the report recomputed differently (`changes`)."""
    text = {k: f"{k} = {fmt(v)} (processed with {fmt(old)})" for k, v, old in differ}
    model = [text[k] for k in text if k.startswith("model.")]
    other = [text[k] for k in text if not k.startswith(("model.", "report."))]
    notes = []
    if model or changes:
        why = (f"for this report's {', '.join(model)}" if model
               else f"by vag {__version__}")
        notes.append(f"the model's numbers are recomputed {why}"
                     + (f": {'; '.join(changes)}" if changes else ""))
    if other:
        notes.append("not applied, as a report only redraws (detection, counts, crepitus and "
                     "the bifurcation estimate are shown as processed; run `vag process` "
                     f"again to apply): {', '.join(other)}")
    return notes


def _fixed(value: float | None, decimals: int, unit: str = "") -> str:
    """`value` with `decimals` decimals and `unit`; '–' when missing."""
    value = _number(value)
    return "–" if value is None else f"{value:.{decimals}f}{unit}"


def _recorded_config(summary: SessionSummary) -> tuple[Config, str | None]:
    """The configuration that summary.json records, read by this version of vag.

    A summary written by another version may lack keys added since or hold keys removed
    since: the keys this version knows are taken from it, the rest from the defaults.
    """
    defaults = load_config()
    recorded = summary.config
    if not isinstance(recorded, dict):
        return defaults, ("summary.json records no configuration; the model lines use the "
                          "defaults")
    try:
        return Config.model_validate(recorded), None
    except ValueError:
        pass
    data = defaults.to_dict()
    for section, values in recorded.items():
        if section in data and isinstance(values, dict):
            data[section].update({k: v for k, v in values.items() if k in data[section]})
    try:
        config = Config.model_validate(data)
    except ValueError:
        return defaults, ("the configuration recorded in summary.json is not valid for "
                          f"vag {__version__}; the model lines use the defaults")
    return config, ("the configuration recorded in summary.json differs in its keys from "
                    f"vag {__version__}'s; the keys it lacks were taken from the defaults")


def _figures(outputs: ProcessOutputs, config: Config, lines: ModelLines,
             notes: list[str]) -> list[Callable[[], RenderedFigure]]:
    """The report's figures, each as a task that draws and encodes it (`vag._fork.run_tasks`);
    `notes` gets what the figures leave out, and why."""
    summary, trace = outputs.summary, outputs.trace
    unit = str(summary.mic_unit or "a.u.")
    settings = {"dpi": config.report.dpi, "max_width_px": config.report.max_width_px}
    figures = []

    def session() -> RenderedFigure:
        fig = plot_session(trace, motions=outputs.motions_table,
                           events=outputs.events_table, mic_unit=unit,
                           bad_spans_s=outputs.bad_spans_s)
        return render_figure(fig, key="fig1_session", number="1",
                             title="The whole session", caption=captions.session(outputs),
                             **settings)
    figures.append(session)

    has_burst = trace["zoom_t_s"].size >= 2
    velocity_mm_s, why = orbit_velocity_mm_s(
        outputs, lines, fallback_fraction=config.report.orbit_velocity_fraction)
    orbit = _orbit(config, velocity_mm_s)
    if not has_burst:
        notes.append("no stick-slip burst was detected, so Figure 2 shows the model's "
                     "orbit only")
    events = outputs.events_table
    if "inferred" in events:  # a slip inferred from its burst's period was not seen: no marker
        events = events.rows(~np.asarray(events["inferred"]).astype(bool))

    def burst() -> RenderedFigure:
        fig = plot_burst(trace["zoom_t_s"], trace["zoom_mic"], trace["zoom_dmic"],
                         orbit=orbit, event_times_s=np.asarray(events["time_s"], dtype=float),
                         mic_unit=unit,
                         no_burst_reason="No stick-slip burst was detected in this session, "
                         "so there is no measured orbit to show.")
        return render_figure(fig, key="fig2_burst", number="2",
                             title="A stick-slip burst in time and in state space"
                             if has_burst else "The model's stick-slip orbit",
                             caption=captions.burst(trace, orbit, why, lines, has_burst),
                             **settings)
    figures.append(burst)

    upward = outputs.upward_table
    if len(upward):
        estimate = _number(summary.estimated_bifurcation_deg_s)
        ci = (_number(summary.estimated_bifurcation_ci_low_deg_s),
              _number(summary.estimated_bifurcation_ci_high_deg_s))

        def velocity() -> RenderedFigure:
            fig = plot_velocity(
                upward, critical_deg_s=lines.critical_deg_s,
                critical_low_damping_deg_s=lines.critical_low_damping_deg_s,
                critical_high_damping_deg_s=lines.critical_high_damping_deg_s,
                damping_ratio=lines.damping_ratio, sliding_radius_mm=lines.sliding_radius_mm,
                crepitus_min_cycles=config.count.crepitus_min_cycles,
                crepitus_skip_s=config.count.crepitus_skip_s,
                estimate_deg_s=estimate, estimate_ci_deg_s=ci,
                confidence_level=config.compare.confidence_level)
            return render_figure(
                fig, key="fig3_velocity", number="3",
                title="Stick-slip cycles against angular velocity",
                caption=captions.velocity(upward, lines, config, estimate, ci), **settings)
        figures.append(velocity)
        if estimate is None:
            notes.append("the bifurcation velocity could not be estimated from these "
                         f"motions (the estimate needs at least "
                         f"{config.compare.min_motions_for_fit} upward motions, with and "
                         "without crepitus)")
    elif summary.has_goniometer:
        notes.append("no upward motion was found, so Figure 3 (cycles against angular "
                     "velocity) could not be drawn")
    else:
        notes.append("Figure 3 (cycles against angular velocity) is not drawn: without a "
                     "goniometer there is no knee angle, so no motions and no cycles per "
                     "motion")
    return figures


def orbit_velocity_mm_s(outputs: ProcessOutputs, lines: ModelLines, *,
                        fallback_fraction: float = 0.85) -> tuple[float, str]:
    """The belt velocity for the model's orbit, mm/s, and why it was chosen.

    The mean sliding velocity of the motion that holds the zoomed burst when it is below
    the model's critical velocity; otherwise `fallback_fraction` of the critical velocity.
    """
    zoom_t = outputs.trace["zoom_t_s"]
    motions, events = outputs.motions_table, outputs.events_table
    if zoom_t.size and len(motions) and len(events) and "motion" in events:
        time_s = np.asarray(events["time_s"], dtype=float)
        inside = (time_s >= zoom_t[0]) & (time_s <= zoom_t[-1])
        numbers = np.asarray(events["motion"], dtype=float)[inside]
        numbers = numbers[~np.isnan(numbers)]
        if len(numbers):
            # The most frequent motion number, the smallest of a tie (pandas' mode).
            values, counts = np.unique(numbers, return_counts=True)
            row = np.asarray(motions["motion"], dtype=float) == values[np.argmax(counts)]
            if row.any():
                v = _sliding_mm_s(motions.rows(row).row(0), lines.sliding_radius_mm)
                if v is not None and 0 < v < 0.98 * lines.critical_mm_s:
                    return v, "the mean sliding velocity of the motion holding the burst"
    return (fallback_fraction * lines.critical_mm_s,
            f"{100 * fallback_fraction:g} % of the model's critical velocity")


def _sliding_mm_s(row: dict[str, Any], radius_mm: float) -> float | None:
    v = _number(row.get("mean_sliding_velocity_mm_s"))
    if v is None:
        w = _number(row.get("mean_angular_velocity_deg_s"))
        v = None if w is None else w * math.pi / 180 * radius_mm
    return v


def _orbit(config: Config, velocity_mm_s: float) -> ModelOrbit | None:
    from vag.model import ModelParams

    return model_orbit(ModelParams.from_config(config.model), velocity_m_s=velocity_mm_s * 1e-3,
                       n_cycles=config.report.orbit_cycles)


def _context(outputs: ProcessOutputs, config: Config, lines: ModelLines,
             figures: list[RenderedFigure], notes: list[str], *,
             changed_keys: list[str]) -> dict[str, Any]:
    s = outputs.summary
    lead, verdict, tail = captions.verdict(s, config)
    motions_table, features_table = motion_tables(
        outputs.motions_table, critical_deg_s=lines.critical_deg_s,
        mic_unit=str(s.mic_unit or "a.u."))
    return {
        "subject_id": str(s.subject_id),
        "subtitle": captions.subtitle(s),
        "verdict_lead": lead, "verdict": verdict, "verdict_tail": tail,
        "notes": notes,
        "figures": figures,
        "subject_table": key_value_table([
            ("subject", s.subject_id), ("age (years)", s.age_years),
            ("sex", s.sex), ("knee", s.knee), ("group", s.group),
            ("goniometer", s.has_goniometer), ("microphone unit", s.mic_unit),
        ]),
        "summary_table": key_value_table(_summary_items(s, outputs.motions_table, lines, config)),
        "annotations_table": annotations_table(outputs.annotations),
        "motions_table": motions_table,
        "features_table": features_table,
        "no_motions_reason": "No motions: this session has no goniometer, so the knee's "
        "motions could not be found." if not s.has_goniometer
        else "No motion was found in the knee angle.",
        "provenance_table": key_value_table(_provenance_items(s, config)),
        "config_table": config_table(config),
        "config_title": f"The effective configuration of this report, the processing's with "
        f"{', '.join(changed_keys)} changed" if changed_keys
        else "The effective configuration of the processing",
    }


def power_label(column: str) -> str | None:
    """``"P 50-250 Hz"`` for the band power column ``power_50_250_hz``; None for another."""
    match = _POWER_COLUMN.fullmatch(column)
    return None if match is None else f"P {match[1]}-{match[2]} Hz"


def motion_tables(motions: ColumnTable, *, critical_deg_s: float,
                  mic_unit: str) -> tuple[Table, Table]:
    """The motions table and the features table of the page, from motions.csv.

    Two tables, so each fits a 1280 px wide window: the motion, its kinematics, counts and
    the model's prediction; then the features stage's columns and any column of
    motions.csv not known here. Headers are ``name`` or ``name\\nunit``.

    Parameters
    ----------
    motions : ColumnTable
        motions.csv as read (`vag.report.outputs.read_process_outputs`).
    critical_deg_s : float
        The critical angular velocity the predictions were made with, deg/s (printed in
        the header of ``predicted_stick_slip``).
    mic_unit : str
        The microphone's unit, for the features' units.
    """
    if "flags" in motions:  # as words, which can wrap: "out of calibration; short"
        motions = motions.with_columns({"flags": np.array(
            ["; ".join(str(f).replace("_", " ").split(";")) for f in motions["flags"]],
            dtype=object)})
    headers = dict(MOTION_HEADERS)
    headers["predicted_stick_slip"] = ("model predicts",
                                       f"|\u2060ω\u2060|\u2060\u00a0<\u00a0{critical_deg_s:.2f}\ndeg/s")
    features = {"motion": headers["motion"], "direction": headers["direction"]}
    for column in motions.columns:
        if column in headers:
            continue
        name, unit = FEATURE_HEADERS.get(column) or (
            (power_label(column), "u²") if power_label(column) else _key_words(column))
        features[column] = (name, unit.replace("u", mic_unit))

    classes = ["excluded" if gone else "" for gone in excluded(motions)]
    if "crepitus" in motions:  # an excluded motion was not counted: no verdict to show
        motions = motions.with_columns({"crepitus": np.array(
            [None if c else v for v, c in zip(np.asarray(motions["crepitus"]).tolist(),
                                              classes, strict=True)], dtype=object)})

    def table(spec: dict[str, tuple[str, str]], row_classes: list[str]) -> Table:
        t = column_table(motions, columns=list(spec))
        return Table([f"{spec[c][0]}\n{spec[c][1]}" if spec[c][1] else spec[c][0]
                      for c in t.columns], t.rows, t.numeric,
                     row_classes=row_classes if any(row_classes) else ())

    # Excluded motions are struck through in the motions table, their reason kept
    return table(headers, classes), table(features, [])


def annotations_table(annotations: Sequence[dict[str, Any]]) -> Table:
    """The session's annotations: BAD spans (not counted) and notes, in time order."""
    rows = []
    for a in annotations:
        onset, duration = _number(a.get("onset_s")), _number(a.get("duration_s"))
        rows.append([fmt(onset, 4), fmt(duration, 4),
                     "BAD: not counted" if a.get("kind") == "bad" else "note",
                     str(a.get("description", ""))])
    return Table(["onset\ns", "duration\ns", "kind", "description"], rows,
                 [True, True, False, False])


def _key_words(key: str) -> tuple[str, str]:
    """A key as words and unit: ``n_gaps_total_s`` -> ``("number of gaps total", "s")``."""
    unit = ""
    for suffix, name in _KEY_UNITS:
        if key.endswith(suffix) and len(key) > len(suffix):
            key, unit = key[:-len(suffix)], name
            break
    words = key.replace("_", " ")
    return ("number of " + words[2:] if words.startswith("n ") else words), unit


def _key_label(key: str) -> str:
    """A key as a label: ``n_gaps_total_s`` -> ``number of gaps total (s)``."""
    words, unit = _key_words(key)
    return f"{words} ({unit})" if unit else words


def _summary_items(s: SessionSummary, motions: ColumnTable, lines: ModelLines,
                   config: Config) -> list[tuple[str, Any]]:
    ci = (s.estimated_bifurcation_ci_low_deg_s, s.estimated_bifurcation_ci_high_deg_s)
    ci_text = None if any(_number(c) is None for c in ci) else \
        f"{float(ci[0]):.2f} to {float(ci[1]):.2f}"
    level = f"{100 * config.compare.confidence_level:g} %"
    agree = None
    counted = motions.rows(~excluded(motions))
    if "agreement" in counted and len(counted):
        n = int(np.asarray(counted["agreement"]).astype(bool).sum())
        agree = f"{n} of {len(counted)} ({100 * n / len(counted):.0f} %)"
    record = s.annotations if isinstance(s.annotations, dict) else {}
    annotated = [("motions cut by BAD annotations", record.get("n_motions_cut")),
                 ("motions excluded by BAD annotations", record.get("n_motions_excluded"))
                 ] if record else []
    rate = _number(s.mic_rate_hz)
    parameter = s.implied_parameter
    xi = f"{lines.damping_ratio:g}"
    return [
        ("crepitus (subject)", s.crepitus),
        ("upward motions", s.n_upward_motions),
        ("upward motions with crepitus", s.n_upward_with_crepitus),
        ("downward motions", s.n_downward_motions),
        ("downward motions with crepitus", s.n_downward_with_crepitus),
        ("stick-slip cycles in upward motions", s.n_cycles_upward),
        ("stick-slip cycles in downward motions", s.n_cycles_downward),
        ("slips detected", s.n_events),
        ("bursts detected", s.n_bursts),
        ("recording duration (s)", _fixed(s.duration_s, 1)),
        ("microphone sample rate (Hz)", None if rate is None else f"{rate:.0f}"),
        (f"model critical angular velocity, ξ = {xi} (deg/s)",
         _fixed(s.critical_angular_velocity_deg_s, 2)),
        (f"model critical sliding velocity, ξ = {xi} (mm/s)",
         _fixed(s.critical_sliding_velocity_mm_s, 2)),
        ("motions where the model's prediction agrees", agree),
        ("estimated bifurcation (deg/s)", _fixed(s.estimated_bifurcation_deg_s, 2)),
        (f"its {level} confidence interval (deg/s)", ci_text),
        ("bifurcation method", s.bifurcation_method),
        ("speed at which the slips stop (deg/s)", _fixed(s.slip_stop_velocity_deg_s, 2)),
        ("implied parameter", _PARAMETER_NAMES.get(str(parameter), parameter)),
        ("implied value", s.implied_parameter_value),
        *annotated,
    ] + [(_key_label(key), value) for key, value in sorted(s.items())
         if key not in _SHOWN_ELSEWHERE and not key.endswith("_sha256")
         and (value is None or isinstance(value, str | int | float))]


def _provenance_items(s: SessionSummary, config: Config) -> list[tuple[str, Any]]:
    items = [
        ("processed by", f"vag {s.vag_version or '?'}"),
        ("report by", f"vag {__version__}"),
        ("processed (UTC)", s.created_utc),
        ("input", s.input),
        ("input sha256", s.input_sha256),
        ("config sha256", s.config_sha256),
        ("processing sha256", s.processing_sha256),
    ] + [(key.removesuffix("_sha256") + " sha256", value) for key, value in sorted(s.items())
         if key.endswith("_sha256") and key not in _SHOWN_ELSEWHERE]
    if s.config_sha256 and s.config_sha256 != config.sha256:
        items.append(("report config sha256", config.sha256))
    items.append(("pipeline", s.pipeline))
    methods = s.methods or {}
    if isinstance(methods, dict):
        items += [(f"stage {stage}", _method_text(value)) for stage, value in methods.items()]
    return items


def _method_text(value: Any) -> str:
    """``{"method": m, "parameters": {...}}`` as ``m (key = value; ...)``."""
    if isinstance(value, dict) and "method" in value:
        params = value.get("parameters") or {}
        text = str(value["method"])
        if isinstance(params, dict) and params:
            text += f" ({fmt(params)})"
        return text
    return fmt(value)


__all__ = ["ModelLines", "model_lines", "motion_tables", "orbit_velocity_mm_s", "power_label",
           "with_model", "write_subject_report"]
