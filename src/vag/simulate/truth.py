"""The ground truth a simulated session carries in ``/truth``.

Datasets (one entry per slip event, per motion or per click):

- ``slip_times_s``: every break-away of the model (a stick-slip cycle starts), s;
  ``slip_motion``: the 1-based motion each falls in, 0 outside every motion.
- ``motion_start_s``, ``motion_end_s``: where the knee's speed rises above and falls
  below ``segment.min_velocity_deg_s`` (0.5 deg/s); ``motion_direction`` ("up"/"down");
  ``motion_mean_angular_velocity_deg_s``: mean |d angle / dt| between start and end;
  ``motion_n_cycles``: break-aways between start and end.
- More per motion: ``motion_onset_s``/``motion_offset_s`` (speed leaves/returns to 0),
  ``motion_nominal_velocity_deg_s``, ``motion_angle_start_deg``/``motion_angle_end_deg``,
  ``motion_mean_sliding_velocity_mm_s``, ``motion_peak_angular_velocity_deg_s``,
  ``motion_n_cycles_steady`` (break-aways on the plateau, between the ramps),
  ``motion_n_cycles_lasting`` (break-aways later than ``count.crepitus_skip_s`` after the
  start), ``motion_predicted_stick_slip`` (mean speed below the critical one) and
  ``motion_crepitus`` (at least ``count.crepitus_min_cycles`` lasting cycles, the count
  stage's definition).
- ``click_times_s``: the impact clicks (not stick-slip).
- ``angle_deg`` and ``angular_velocity_deg_s``: the true knee kinematics at
  ``angle_rate_hz`` (attribute), from t = 0.

Attributes: the subject's model (``damping_ratio``, ``friction_difference``,
``normal_force_n``, ``mu_static``, ``mu_dynamic``, ...), ``critical_angular_velocity_deg_s``
and ``critical_sliding_velocity_mm_s``, and the acquisition settings.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vag.model import (
    ModelParams,
    angular_velocity_deg_s,
    critical_velocity_m_s,
    sliding_velocity_mm_s,
)
from vag.simulate.protocol import Protocol


def motion_truth_table(protocol: Protocol, slip_times_s: np.ndarray, *,
                       threshold_deg_s: float, critical_deg_s: float,
                       sliding_radius_mm: float, crepitus_min_cycles: int,
                       crepitus_skip_s: float) -> dict[str, Any]:
    """The per-motion and per-slip datasets of ``/truth``."""
    slips = np.asarray(slip_times_s, dtype=float)
    tr = protocol.motion_truth(threshold_deg_s)
    n = len(protocol.motions)
    counts = np.zeros(n, dtype=np.int64)
    steady = np.zeros(n, dtype=np.int64)
    lasting = np.zeros(n, dtype=np.int64)
    peak = np.zeros(n)
    slip_motion = np.zeros(slips.size, dtype=np.int64)
    t_grid = protocol.grid_time_s
    for i, m in enumerate(protocol.motions):
        inside = (slips >= tr.start_s[i]) & (slips <= tr.end_s[i])
        counts[i] = int(np.count_nonzero(inside))
        slip_motion[inside] = i + 1
        plateau = (slips > m.onset_s + m.ramp_s) & (slips < m.offset_s - m.ramp_s)
        steady[i] = int(np.count_nonzero(plateau))
        lasting[i] = int(np.count_nonzero(inside & (slips > tr.start_s[i] + crepitus_skip_s)))
        sel = (t_grid >= m.onset_s) & (t_grid <= m.offset_s)
        peak[i] = float(np.abs(protocol.angular_velocity_deg_s[sel]).max()) if sel.any() else 0
    mean = tr.mean_angular_velocity_deg_s
    return {
        "slip_times_s": slips,
        "slip_motion": slip_motion,
        "motion_start_s": tr.start_s,
        "motion_end_s": tr.end_s,
        "motion_direction": np.array(tr.direction, dtype=object),
        "motion_mean_angular_velocity_deg_s": mean,
        "motion_n_cycles": counts,
        "motion_n_cycles_steady": steady,
        "motion_n_cycles_lasting": lasting,
        "motion_onset_s": np.array([m.onset_s for m in protocol.motions]),
        "motion_offset_s": np.array([m.offset_s for m in protocol.motions]),
        "motion_nominal_velocity_deg_s": tr.nominal_velocity_deg_s,
        "motion_peak_angular_velocity_deg_s": peak,
        "motion_angle_start_deg": tr.angle_start_deg,
        "motion_angle_end_deg": tr.angle_end_deg,
        "motion_mean_sliding_velocity_mm_s": sliding_velocity_mm_s(
            mean, sliding_radius_mm=sliding_radius_mm),
        "motion_predicted_stick_slip": (mean < critical_deg_s) & (mean > 0),
        # Crepitus is lasting stick-slip, defined as the count stage defines it (cycles
        # later than crepitus_skip_s after the start), not the short burst that the start
        # ramp gives every motion while it passes the stick-slip speeds
        # (docs/simulator.md, "Ramps").
        "motion_crepitus": lasting >= crepitus_min_cycles,
    }


def train_slips(slip_times_s: np.ndarray, *, max_gap_s: float, min_slips: int) -> np.ndarray:
    """Which slips belong to a stick-slip *train*: a run of at least `min_slips` slips whose
    consecutive gaps are at most `max_gap_s` (the detector's burst rule, ``[detect]``
    ``min_burst_events`` and ``max_event_gap_ms``, applied to the truth).

    A single break-away that no other follows within `max_gap_s` (a knee sliding through a
    lubricated patch sticks once at its exit and slides on) is a stick-slip event but no
    cycle of a train: one transient, which neither a listener nor a detector tells from a
    click. The count target of issue 13 counts the slips of trains; the evaluations print
    the count of every slip (``motion_n_cycles``) beside it.

    Parameters
    ----------
    slip_times_s : np.ndarray [shape=(n,)]
        Break-away times, s (any order).
    max_gap_s : float
    min_slips : int

    Returns
    -------
    np.ndarray [shape=(n,), bool]
        In the order of `slip_times_s`.
    """
    t = np.asarray(slip_times_s, dtype=float)
    out = np.zeros(t.size, dtype=bool)
    if t.size == 0:
        return out
    order = np.argsort(t, kind="stable")
    run = np.concatenate(([0], np.cumsum(np.diff(t[order]) > max_gap_s)))
    size = np.bincount(run)
    out[order] = size[run] >= min_slips
    return out


def model_attrs(params: ModelParams) -> dict[str, Any]:
    """The subject's model parameters and bifurcation, as ``/truth`` attributes."""
    vc_mm_s = critical_velocity_m_s(params) * 1e3
    return {
        "damping_ratio": float(params.damping_ratio),
        "friction_difference": float(params.friction_difference),
        "normal_force_n": float(params.normal_force_n),
        "mu_static": float(params.mu_static),
        "mu_dynamic": float(params.mu_dynamic),
        "mass_kg": float(params.mass_kg),
        "stiffness_n_per_m": float(params.stiffness_n_per_m),
        "sliding_radius_mm": float(params.sliding_radius_mm),
        "critical_sliding_velocity_mm_s": float(vc_mm_s),
        "critical_angular_velocity_deg_s": float(angular_velocity_deg_s(
            vc_mm_s, sliding_radius_mm=params.sliding_radius_mm)),
    }
