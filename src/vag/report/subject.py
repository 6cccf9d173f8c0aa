"""The per-subject report: `write_subject_report(out_dir)` on a `vag process` output."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from vag import __version__
from vag._atomic import write_bytes, write_text
from vag.config import Config, load_config, with_overrides
from vag.report import captions
from vag.report.figures import plot_burst, plot_session, plot_velocity
from vag.report.html import (
    RenderedFigure,
    Table,
    config_table,
    fmt,
    frame_table,
    key_value_table,
    render,
    render_figure,
)
from vag.report.orbit import ModelOrbit, model_orbit
from vag.report.outputs import ProcessOutputs, read_process_outputs

REPORT_FILE = "report.html"
FIGURES_DIR = "figures"
#: The subject report's figures, by file stem.
FIGURE_KEYS = ("fig1_session", "fig2_burst", "fig3_velocity")

#: Motion columns shown in the report, with their headers.
MOTION_HEADERS = {
    "motion": "motion", "direction": "direction", "t_start_s": "start (s)",
    "t_end_s": "end (s)", "duration_s": "duration (s)", "angle_start_deg": "from (deg)",
    "angle_end_deg": "to (deg)", "mean_angular_velocity_deg_s": "mean |ω| (deg/s)",
    "mean_sliding_velocity_mm_s": "sliding (mm/s)", "velocity_cv": "velocity CV",
    "n_cycles": "cycles", "crepitus": "crepitus", "predicted_stick_slip": "model predicts",
    "agreement": "agrees", "flags": "flags", "vms": "VMS", "r4": "R4",
    "power_50_250_hz": "P 50-250 Hz", "power_250_450_hz": "P 250-450 Hz", "rms": "RMS",
    "spectral_centroid_hz": "centroid (Hz)",
}


#: Summary keys that have their own row (in any table); the other scalars are appended
#: to the summary table as they are, so a field added to summary.json is never hidden.
_SHOWN_ELSEWHERE = {
    "subject_id", "age_years", "sex", "knee", "group", "has_goniometer", "mic_unit",
    "crepitus", "n_upward_motions", "n_upward_with_crepitus", "n_downward_motions",
    "n_downward_with_crepitus", "n_events", "n_bursts", "critical_angular_velocity_deg_s",
    "critical_sliding_velocity_mm_s", "estimated_bifurcation_deg_s",
    "estimated_bifurcation_ci_low_deg_s", "estimated_bifurcation_ci_high_deg_s",
    "bifurcation_method", "implied_parameter", "implied_parameter_value", "vag_version",
    "created_utc", "input", "input_sha256", "config_sha256", "pipeline", "methods",
    "warnings", "config",
}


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
                         overrides: Sequence[str] = ()) -> Path:
    """Write ``report.html`` and ``figures/*.png`` into a `vag process` output folder.

    Parameters
    ----------
    out_dir : str or Path
        The folder with ``summary.json``, ``motions.csv``, ``events.csv``, ``trace.npz``.
    config : Config, optional
        The configuration for the model lines and the ``[report]`` settings; by default
        the effective configuration recorded in ``summary.json`` (the one the session was
        processed with).
    overrides : sequence of str
        ``section.key=value`` changes applied on top (of `config`, or of the recorded
        configuration), e.g. ``["model.damping_ratio=0.34"]``.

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
    outputs = read_process_outputs(out_dir)
    notes: list[str] = [str(w) for w in outputs.summary.get("warnings") or []]
    if config is None:
        config, note = _recorded_config(outputs.summary)
        if note:
            notes.append(note)
    config = with_overrides(config, overrides)
    lines = model_lines(config)
    figures = _figures(outputs, config, lines, notes)
    page = render("subject.html", **_context(outputs, config, lines, figures, notes))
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


def _recorded_config(summary: dict[str, Any]) -> tuple[Config, str | None]:
    """The configuration that summary.json records, read by this version of vag.

    A summary written by another version may lack keys added since or hold keys removed
    since: the keys this version knows are taken from it, the rest from the defaults.
    """
    defaults = load_config()
    recorded = summary.get("config")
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
             notes: list[str]) -> list[RenderedFigure]:
    summary, trace = outputs.summary, outputs.trace
    unit = str(summary.get("mic_unit") or "a.u.")
    settings = {"dpi": config.report.dpi, "max_width_px": config.report.max_width_px}
    figures = []

    fig = plot_session(trace, motions=outputs.motions, events=outputs.events, mic_unit=unit)
    figures.append(render_figure(fig, key="fig1_session", number="1",
                                 title="The whole session",
                                 caption=captions.session(outputs), **settings))

    has_burst = trace["zoom_t_s"].size >= 2
    velocity_mm_s, why = orbit_velocity_mm_s(
        outputs, lines, fallback_fraction=config.report.orbit_velocity_fraction)
    orbit = _orbit(config, velocity_mm_s)
    if not has_burst:
        notes.append("no stick-slip burst was detected, so Figure 2 shows the model's "
                     "orbit only")
    fig = plot_burst(trace["zoom_t_s"], trace["zoom_mic"], trace["zoom_dmic"], orbit=orbit,
                     event_times_s=outputs.events["time_s"].to_numpy(float), mic_unit=unit,
                     no_burst_reason="No stick-slip burst was detected in this session, "
                     "so there is no measured orbit to show.")
    figures.append(render_figure(fig, key="fig2_burst", number="2",
                                 title="A stick-slip burst in time and in state space"
                                 if has_burst else "The model's stick-slip orbit",
                                 caption=captions.burst(trace, orbit, why, lines, has_burst),
                                 **settings))

    upward = outputs.upward
    if len(upward):
        estimate = _number(summary.get("estimated_bifurcation_deg_s"))
        ci = (_number(summary.get("estimated_bifurcation_ci_low_deg_s")),
              _number(summary.get("estimated_bifurcation_ci_high_deg_s")))
        fig = plot_velocity(
            upward, critical_deg_s=lines.critical_deg_s,
            critical_low_damping_deg_s=lines.critical_low_damping_deg_s,
            critical_high_damping_deg_s=lines.critical_high_damping_deg_s,
            damping_ratio=lines.damping_ratio, sliding_radius_mm=lines.sliding_radius_mm,
            crepitus_min_cycles=config.count.crepitus_min_cycles,
            crepitus_skip_s=config.count.crepitus_skip_s,
            estimate_deg_s=estimate, estimate_ci_deg_s=ci,
            confidence_level=config.compare.confidence_level)
        figures.append(render_figure(
            fig, key="fig3_velocity", number="3",
            title="Stick-slip cycles against angular velocity",
            caption=captions.velocity(upward, lines, config, estimate, ci), **settings))
        if estimate is None:
            notes.append("the bifurcation velocity could not be estimated from these "
                         f"motions (the estimate needs at least "
                         f"{config.compare.min_motions_for_fit} upward motions, with and "
                         "without crepitus)")
    elif summary.get("has_goniometer"):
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
    motions, events = outputs.motions, outputs.events
    if zoom_t.size and len(motions) and len(events) and "motion" in events:
        inside = events[(events["time_s"] >= zoom_t[0]) & (events["time_s"] <= zoom_t[-1])]
        numbers = inside["motion"].dropna()
        if len(numbers):
            row = motions[motions["motion"] == numbers.mode().iloc[0]]
            if len(row):
                v = _sliding_mm_s(row.iloc[0], lines.sliding_radius_mm)
                if v is not None and 0 < v < 0.98 * lines.critical_mm_s:
                    return v, "the mean sliding velocity of the motion holding the burst"
    return (fallback_fraction * lines.critical_mm_s,
            f"{100 * fallback_fraction:g} % of the model's critical velocity")


def _sliding_mm_s(row: pd.Series, radius_mm: float) -> float | None:
    v = _number(row.get("mean_sliding_velocity_mm_s"))
    if v is None:
        w = _number(row.get("mean_angular_velocity_deg_s"))
        v = None if w is None else w * math.pi / 180 * radius_mm
    return v


def _orbit(config: Config, velocity_mm_s: float) -> ModelOrbit | None:
    from vag.model import ModelParams

    return model_orbit(ModelParams.from_config(config.model), velocity_m_s=velocity_mm_s * 1e-3,
                       n_cycles=config.report.orbit_cycles)


def _number(value: Any) -> float | None:
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _context(outputs: ProcessOutputs, config: Config, lines: ModelLines,
             figures: list[RenderedFigure], notes: list[str]) -> dict[str, Any]:
    s = outputs.summary
    lead, verdict, tail = captions.verdict(s, config)
    motion_columns = list(MOTION_HEADERS) + [c for c in outputs.motions.columns
                                             if c not in MOTION_HEADERS]
    motions = frame_table(outputs.motions, columns=motion_columns)
    motions = Table([MOTION_HEADERS.get(c, c) for c in motions.columns], motions.rows,
                    motions.numeric)
    return {
        "subject_id": str(s["subject_id"]),
        "subtitle": captions.subtitle(s),
        "verdict_lead": lead, "verdict": verdict, "verdict_tail": tail,
        "notes": notes,
        "figures": figures,
        "subject_table": key_value_table([
            ("subject", s["subject_id"]), ("age (years)", s.get("age_years")),
            ("sex", s.get("sex")), ("knee", s.get("knee")), ("group", s.get("group")),
            ("goniometer", s.get("has_goniometer")), ("microphone unit", s.get("mic_unit")),
        ]),
        "summary_table": key_value_table(_summary_items(s, lines)),
        "motions_table": motions,
        "no_motions_reason": "No motions: this session has no goniometer, so the knee's "
        "motions could not be found." if not s.get("has_goniometer")
        else "No motion was found in the knee angle.",
        "provenance_table": key_value_table(_provenance_items(s, config)),
        "config_table": config_table(config),
    }


def _summary_items(s: dict[str, Any], lines: ModelLines) -> list[tuple[str, Any]]:
    ci = (s.get("estimated_bifurcation_ci_low_deg_s"), s.get("estimated_bifurcation_ci_high_deg_s"))
    ci_text = None if any(_number(c) is None for c in ci) else \
        f"{float(ci[0]):.4g} to {float(ci[1]):.4g}"
    return [
        ("crepitus (subject)", s.get("crepitus")),
        ("upward motions", s.get("n_upward_motions")),
        ("upward motions with crepitus", s.get("n_upward_with_crepitus")),
        ("downward motions", s.get("n_downward_motions")),
        ("downward motions with crepitus", s.get("n_downward_with_crepitus")),
        ("slips detected", s.get("n_events")),
        ("bursts detected", s.get("n_bursts")),
        ("model critical angular velocity (deg/s)",
         s.get("critical_angular_velocity_deg_s", lines.critical_deg_s)),
        ("model critical sliding velocity (mm/s)",
         s.get("critical_sliding_velocity_mm_s", lines.critical_mm_s)),
        ("estimated bifurcation (deg/s)", s.get("estimated_bifurcation_deg_s")),
        ("its confidence interval (deg/s)", ci_text),
        ("bifurcation method", s.get("bifurcation_method")),
        ("implied parameter", s.get("implied_parameter")),
        ("implied value", s.get("implied_parameter_value")),
    ] + [(key, value) for key, value in sorted(s.items())
         if key not in _SHOWN_ELSEWHERE and (value is None or isinstance(value, str | int | float))]


def _provenance_items(s: dict[str, Any], config: Config) -> list[tuple[str, Any]]:
    items = [
        ("processed by", f"vag {s.get('vag_version', '?')}"),
        ("report by", f"vag {__version__}"),
        ("processed (UTC)", s.get("created_utc")),
        ("input", s.get("input")),
        ("input sha256", s.get("input_sha256")),
        ("config sha256", s.get("config_sha256")),
    ]
    if s.get("config_sha256") and s.get("config_sha256") != config.sha256:
        items.append(("report config sha256", config.sha256))
    items.append(("pipeline", s.get("pipeline")))
    methods = s.get("methods") or {}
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


__all__ = ["ModelLines", "model_lines", "orbit_velocity_mm_s", "write_subject_report"]
