"""Annotations stage: what the BAD spans of a session take out of the counts.

- Detection takes no slip from a BAD span and leaves it out of the noise floor
  (`vag.pipeline.detect`'s ``exclude_s``).
- A motion that overlaps a BAD span is cut to the longest part of it outside every BAD
  span when that part lasts at least ``[segment] min_duration_s`` (flag ``cut``), and is
  excluded otherwise (flag ``excluded``): its counts, prediction and features are left
  empty in motions.csv and it enters neither the summary's counts, the comparison with
  the model, the bifurcation estimate nor the cohort. The ``annotation`` column names
  the BAD annotations that cut or excluded each motion.

Motion numbers are those of segmentation, before any cut, so ``vag annotate --motion N``
means the same motion whatever the annotations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from vag.io.annotations import Annotations
from vag.pipeline._columns import ColumnTable
from vag.pipeline.segment import Motions

#: motions.csv column added for an annotated session: the BAD annotations of each motion.
ANNOTATION_COLUMN = "annotation"
#: motions.csv columns left empty for an excluded motion.
BLANK_WHEN_EXCLUDED = ("n_cycles", "n_lasting_cycles", "crepitus", "predicted_stick_slip",
                       "agreement")
_BOOL_COLUMNS = ("crepitus", "predicted_stick_slip", "agreement")


@dataclass(frozen=True)
class MotionExclusion:
    """Motions after the BAD spans, and why each was changed.

    Attributes
    ----------
    motions : Motions
        Cut motions have their new times, angles and speeds; excluded ones keep theirs.
    excluded : np.ndarray [shape=(n_motions,), bool]
    reasons : tuple of str
        Per motion, the descriptions of the BAD spans it overlapped ("" for none).
    """

    motions: Motions
    excluded: np.ndarray
    reasons: tuple[str, ...]

    @property
    def usable(self) -> np.ndarray:
        """Boolean mask of the motions that are counted."""
        return ~self.excluded


def _free_parts(a: float, b: float, spans: list[tuple[float, float]]
                ) -> list[tuple[float, float]]:
    """The parts of [a, b] outside every span of `spans` (sorted, may overlap)."""
    parts, lo = [], a
    for s, e in sorted(spans):
        if s > lo:
            parts.append((lo, min(s, b)))
        lo = max(lo, e)
        if lo >= b:
            break
    if lo < b:
        parts.append((lo, b))
    return [(p, q) for p, q in parts if q > p]


def exclude_motions(
    motions: Motions,
    annotations: Annotations,
    *,
    t_s: np.ndarray,
    angle_deg: np.ndarray,
    angular_velocity_deg_s: np.ndarray,
    sampling_rate: float,
    min_duration_s: float,
    smoothing_s: float,
) -> MotionExclusion:
    """Cut or exclude the motions that overlap a BAD span of `annotations`.

    Parameters
    ----------
    motions : Motions
        From the segment stage.
    annotations : Annotations
        The session's annotations (only BAD spans of positive duration matter).
    t_s, angle_deg, angular_velocity_deg_s : np.ndarray [shape=(n,)]
        The kinematics signals the motions were found on (s, deg, deg/s).
    sampling_rate : float
        Their rate, Hz.
    min_duration_s : float
        A cut motion must keep at least this, s (``[segment] min_duration_s``).
    smoothing_s : float
        The segment stage's smoothing, s, for the cut motion's velocity CV.

    Returns
    -------
    MotionExclusion
    """
    n = len(motions)
    bad = [a for a in annotations.bad if a.duration > 0]
    start, end = motions.start_s.copy(), motions.end_s.copy()
    ang0, ang1 = motions.angle_start_deg.copy(), motions.angle_end_deg.copy()
    mean_v, cv = motions.mean_angular_velocity_deg_s.copy(), motions.velocity_cv.copy()
    excluded = np.zeros(n, dtype=bool)
    cut = np.zeros(n, dtype=bool)
    reasons = [""] * n
    width = max(1, round(smoothing_s * sampling_rate))
    smooth = ndimage.uniform_filter1d(np.asarray(angular_velocity_deg_s, dtype=float), width,
                                      mode="nearest") if len(t_s) else np.zeros(0)
    for k in range(n):
        a, b = float(motions.start_s[k]), float(motions.end_s[k])
        hits = [x for x in bad if x.onset < b and x.end > a]
        if not hits:
            continue
        reasons[k] = "; ".join(dict.fromkeys(x.description for x in hits))
        parts = _free_parts(a, b, [(x.onset, x.end) for x in hits])
        best = max(parts, key=lambda p: p[1] - p[0], default=None)
        inside = np.flatnonzero((t_s >= best[0]) & (t_s <= best[1])) if best else []
        if best is None or len(inside) < 2 or t_s[inside[-1]] - t_s[inside[0]] < min_duration_s:
            excluded[k] = True
            continue
        i0, i1 = int(inside[0]), int(inside[-1])
        cut[k] = True
        start[k], end[k] = t_s[i0], t_s[i1]
        ang0[k], ang1[k] = angle_deg[i0], angle_deg[i1]
        mean_v[k] = abs(ang1[k] - ang0[k]) / (end[k] - start[k])
        speed = np.abs(smooth[i0:i1 + 1])
        cv[k] = speed.std() / speed.mean() if speed.mean() > 0 else np.inf
    result = Motions(start, end, motions.direction, ang0, ang1, mean_v, cv, motions.flags)
    if cut.any():
        result = result.with_flag(cut, "cut")
    if excluded.any():
        result = result.with_flag(excluded, "excluded")
    return MotionExclusion(result, excluded, tuple(reasons))


def mark_motions_table(table: ColumnTable, exclusion: MotionExclusion) -> ColumnTable:
    """motions.csv of an annotated session: the reasons column, excluded rows emptied.

    The boolean columns become the words ``true``/``false`` (as motions.csv writes them)
    with an empty cell for an excluded motion; counts become integers with empty cells;
    the features of an excluded motion are NaN (empty).
    """
    gone = exclusion.excluded
    columns, missing = {}, {}
    for column in BLANK_WHEN_EXCLUDED:
        if column not in table:
            continue
        if column in _BOOL_COLUMNS:
            words = np.where(np.asarray(table[column], dtype=bool), "true",
                             "false").astype(object)
            words[gone] = ""
            columns[column] = words
        else:
            columns[column], missing[column] = np.asarray(table[column]), gone.copy()
    base = list(table.columns)
    flags_at = base.index("flags") + 1 if "flags" in base else len(base)
    for column in base[flags_at:]:
        values = table[column]
        if column not in BLANK_WHEN_EXCLUDED and isinstance(values, np.ndarray) \
                and values.dtype.kind == "f":
            columns[column] = np.where(gone, np.nan, values)
    marked = table.with_columns(columns, missing)
    order = [*base[:flags_at], ANNOTATION_COLUMN, *base[flags_at:]]
    return marked.with_columns({ANNOTATION_COLUMN: list(exclusion.reasons)}).select(order)


def summary_record(annotations: Annotations, exclusion: MotionExclusion | None
                   ) -> dict[str, object]:
    """The ``annotations`` entry of summary.json: what was applied, and what it did."""
    n_cut = n_excluded = 0
    up_left = None
    if exclusion is not None:
        flags = exclusion.motions.flags
        n_cut = sum("cut" in f for f in flags)
        n_excluded = int(exclusion.excluded.sum())
        up_left = int((exclusion.motions.is_up & exclusion.usable).sum())
    return {
        "applied": annotations.to_records(),
        "sha256": annotations.sha256(),
        "n_bad": len(annotations.bad),
        "n_notes": len(annotations.notes),
        "n_motions_cut": n_cut,
        "n_motions_excluded": n_excluded,
        "n_usable_upward_motions": up_left,
    }
