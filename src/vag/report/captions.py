"""The sentences of the subject report: verdict, subtitle and figure captions.

Captions quote the numbers of this session, so each figure can be read on its own.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vag._summary import SessionSummary


def _v(value: Any, spec: str = ".3g") -> str:
    try:
        return format(float(value), spec)
    except (TypeError, ValueError):
        return "–"


def subtitle(s: SessionSummary) -> str:
    """Who and what: age, sex, knee, group, the input file."""
    parts = []
    if s.age_years is not None:
        parts.append(f"age {_v(s['age_years'], '.0f')} years")
    sex = {"F": "female", "M": "male"}.get(str(s.sex))
    if sex:
        parts.append(sex)
    if s.knee:
        parts.append(f"{s['knee']} knee")
    if s.group:
        parts.append(f"group {s['group']}")
    if s.input:
        parts.append(f"session {s['input']}")
    return " · ".join(parts)


def verdict(s: SessionSummary, config) -> tuple[str, str, str]:
    """The one-line result, as (lead, emphasised verdict, rest)."""
    crepitus = s.crepitus
    word = "yes" if crepitus else "no" if crepitus is not None else "unknown"
    record = s.annotations if isinstance(s.annotations, dict) else {}
    if s.has_goniometer and crepitus is None and record.get("n_motions_excluded"):
        return "Crepitus:", "unknown", (": no usable motion. Every upward motion overlaps a "
                                        "BAD annotation and was excluded, so nothing could be "
                                        "counted (this is not an absence of crepitus).")
    if s.has_goniometer:
        n_up, n_crep = s.n_upward_motions, s.n_upward_with_crepitus
        tail = (f": {n_crep} of {n_up} upward motions had lasting stick-slip (at least "
                f"{config.count.crepitus_min_cycles} cycles later than "
                f"{config.count.crepitus_skip_s:g} s after the motion's start).")
    else:
        tail = (f": {s.get('n_bursts', '–')} stick-slip bursts ({s.get('n_events', '–')} "
                "slips) over the whole recording; no goniometer, so no motions.")
    return "Crepitus:", word, tail


def session(outputs) -> str:
    """Caption of Figure 1."""
    trace, events, summary = outputs.trace, outputs.events_table, outputs.summary
    n_up = len(outputs.upward_table)
    if len(events):
        burst = np.asarray(events["burst"], dtype=float)
        n_bursts = int(np.unique(burst[~np.isnan(burst)]).size)
    else:
        n_bursts = 0
    unit = summary.mic_unit or "a.u."
    text = (f"Microphone signal ({unit}) drawn as its minimum and maximum in "
            f"{trace['t_mic_s'].size} time bins")
    if trace["t_angle_s"].size:
        text += (", and the knee flexion angle (0° = full extension, 90° = seated with the "
                 f"shank hanging). Shaded: the {n_up} upward motions (extensions, where the "
                 "angle decreases).")
    else:
        text += ". No goniometer was recorded, so the knee angle and the motions are absent."
    text += (f" Bars along the top: the {n_bursts} detected stick-slip bursts "
             f"({len(events)} slips in all), each from its first to its last slip.")
    n_bad = len(outputs.bad_spans_s)
    if n_bad:
        text += (f" Hatched grey: the {n_bad} BAD annotation{'s' if n_bad > 1 else ''}, "
                 "spans left out of the detection and the counts.")
    return text


def burst(trace, orbit, why: str, lines, has_burst: bool) -> str:
    """Caption of Figure 2."""
    text = ""
    if has_burst:
        t = trace["zoom_t_s"]
        text += (f"Top: the band-passed microphone signal over {(t[-1] - t[0]) * 1e3:.0f} ms "
                 "inside the longest detected burst, triangles at the detected slips. "
                 "Bottom left: the same signal against its time derivative; each stick-slip "
                 "cycle draws one loop. ")
    else:
        text += "No burst was detected, so there is no measured orbit. "
    if orbit is None:
        text += "The model does not stick-slip at the chosen velocity."
        return text
    v = orbit.velocity_m_s * 1e3
    w = v / lines.sliding_radius_mm * 180 / np.pi
    text += (f"{'Bottom right' if has_burst else 'Right'}: the model's steady cycles at a "
             f"sliding velocity of {v:.2f} mm/s ({w:.2f} deg/s; {why}; critical "
             f"{lines.critical_mm_s:.2f} mm/s): the mass's velocity relative to the "
             "belt, x' − v, against its acceleration x''. Stick is the point (0, 0); the "
             "acceleration jumps at break-away and at re-stick (the vertical segments) and "
             "the slip draws the arc, so each cycle closes one loop, as each slip transient "
             "does in the measured orbit. Each axis is scaled by its peak magnitude: the "
             "shapes compare, the amplitudes do not (the measured signal passes through "
             "tissue, transducer and band-pass, which round the model's corners).")
    return text


def velocity(upward: Any, lines, config, estimate, ci) -> str:
    """Caption of Figure 3 (`upward`: the upward motions, a ColumnTable or DataFrame)."""
    n_crep = int(np.asarray(upward["crepitus"]).astype(bool).sum())
    lasting = "n_lasting_cycles" in upward
    counted = (f"Stick-slip cycles later than {config.count.crepitus_skip_s:g} s into each of "
               if lasting else "Stick-slip cycles counted in each of ")
    text = (f"{counted}the {len(upward)} upward motions against "
            "its mean knee angular velocity (top axis: the sliding velocity, R = "
            f"{lines.sliding_radius_mm:g} mm). Filled circles: the {n_crep} motions with "
            f"crepitus (at least {config.count.crepitus_min_cycles} cycles later than "
            f"{config.count.crepitus_skip_s:g} s into the motion: the first cycles of every "
            "motion, made while the knee accelerates from rest, do not count"
            f"{'; dotted line' if lasting else ''}); "
            "open squares: the others. Solid line: the model's critical angular velocity, "
            f"{lines.critical_deg_s:.2f} deg/s with ξ = {lines.damping_ratio:g}, below "
            "which it predicts stick-slip; dashed: the same with ξ 25 % lower "
            f"({lines.critical_low_damping_deg_s:.2f} deg/s) and 25 % higher "
            f"({lines.critical_high_damping_deg_s:.2f} deg/s): more damping, a lower "
            "critical velocity.")
    if estimate is not None:
        text += f" Dash-dotted purple: the bifurcation velocity estimated from these motions, " \
                f"{estimate:.2f} deg/s"
        if ci[0] is not None and ci[1] is not None:
            level = config.compare.confidence_level * 100
            text += f" (shaded: {level:g} % interval {ci[0]:.2f} to {ci[1]:.2f} deg/s)"
        text += "."
    else:
        text += " The data's bifurcation velocity could not be estimated."
    return text
