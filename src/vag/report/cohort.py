"""The cohort report: `write_cohort_report` on a batch's cohort table and its statistics."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vag import __version__
from vag._atomic import write_bytes, write_text
from vag.config import Config, load_config
from vag.errors import ParameterError
from vag.report.figures import plot_prevalence
from vag.report.html import (
    Link,
    Table,
    config_table,
    fmt,
    frame_table,
    key_value_table,
    render,
    render_figure,
)

if TYPE_CHECKING:
    import pandas as pd

COHORT_REPORT_FILE = "cohort_report.html"
FIGURES_DIR = "figures"
_GROUP_COLUMNS = ("group", "n_subjects", "n_crepitus", "prevalence", "wilson_low",
                  "wilson_high")
_SESSION_HEADERS = {
    "subject_id": "subject", "age_years": "age (years)", "sex": "sex", "knee": "knee",
    "group": "recorded group", "n_upward_motions": "upward",
    "n_upward_with_crepitus": "with crepitus",
    "crepitus": "crepitus", "estimated_bifurcation_deg_s": "bifurcation (deg/s)",
    "session_file": "session",
}


def write_cohort_report(cohort_dir: str | Path, *, table: pd.DataFrame, stats: Any,
                        config: Config | None = None) -> Path:
    """Write ``cohort_report.html`` and ``figures/fig7_prevalence.png`` into `cohort_dir`.

    Parameters
    ----------
    cohort_dir : str or Path
        The batch output folder.
    table : pandas.DataFrame
        The cohort table (``cohort.csv``), one row per session.
    stats : vag.cohort.CohortStats
        Its statistics (`vag.cohort.cohort_statistics`).
    config : Config, optional
        For the ``[report]`` settings and the provenance; the defaults when omitted.

    Returns
    -------
    Path
        The written ``cohort_report.html``.

    Raises
    ------
    ParameterError
        When `stats.groups` lacks a column the figure needs.
    """
    cohort_dir = Path(cohort_dir)
    config = config or load_config()
    groups = stats.groups
    missing = [c for c in _GROUP_COLUMNS if c not in groups.columns]
    if missing:
        raise ParameterError(f"cohort statistics lack group column(s) {', '.join(missing)}")
    fig = plot_prevalence(groups["group"].astype(str).tolist(),
                          groups["n_subjects"].astype(int).tolist(),
                          groups["n_crepitus"].astype(int).tolist(),
                          wilson_low=groups["wilson_low"].astype(float).tolist(),
                          wilson_high=groups["wilson_high"].astype(float).tolist(),
                          confidence_level=float(getattr(stats, "confidence_level", 0.95)))
    level = 100 * float(getattr(stats, "confidence_level", 0.95))
    figure = render_figure(
        fig, key="fig7_prevalence", number="7", title="Crepitus prevalence by age group",
        caption=(f"Subjects with (lower box) and without (upper box) crepitus in each age "
                 f"group, as a percentage of the group; the number of subjects is printed "
                 f"in each box. Error bars: Wilson {level:g} % interval of the prevalence. "
                 "A subject has crepitus when any upward motion of any of their sessions "
                 "had stick-slip crepitus; a subject with two knees counts once."),
        dpi=config.report.dpi, max_width_px=config.report.max_width_px)

    n_grouped = int(getattr(stats, "n_grouped", groups["n_subjects"].sum()))
    n_crep = int(groups["n_crepitus"].sum())
    context = {
        "n_sessions": int(getattr(stats, "n_sessions", len(table))),
        "subtitle": f"{int(getattr(stats, 'n_subjects', n_grouped))} subjects; age groups "
        f"{', '.join(groups['group'].astype(str))} years",
        "verdict_lead": "Crepitus prevalence:",
        "verdict": f"{n_crep} of {n_grouped} subjects"
        + (f" ({100 * n_crep / n_grouped:.0f} %)" if n_grouped else ""),
        "verdict_tail": " in the age groups.",
        "notes": [str(w) for w in getattr(stats, "warnings", ())],
        "figures": [figure],
        "groups_table": _groups_table(groups),
        "tests_table": _tests_table(stats),
        "sessions_table": _sessions_table(table, cohort_dir),
        "provenance_table": key_value_table([
            ("report by", f"vag {__version__}"),
            ("age bins (years)", list(getattr(stats, "age_bins", ()))),
            ("confidence level", getattr(stats, "confidence_level", None)),
            ("config sha256", config.sha256),
        ]),
        "config_table": config_table(config),
    }
    page = render("cohort.html", **context)
    write_bytes(cohort_dir / FIGURES_DIR / figure.file_name, figure.png)
    path = cohort_dir / COHORT_REPORT_FILE
    write_text(path, page)
    return path


def _groups_table(groups: pd.DataFrame) -> Table:
    rows = []
    for r in groups.itertuples(index=False):
        prevalence = None if _nan(r.prevalence) else f"{100 * r.prevalence:.0f} %"
        interval = None if _nan(r.wilson_low) or _nan(r.wilson_high) else \
            f"{100 * r.wilson_low:.0f} to {100 * r.wilson_high:.0f} %"
        rows.append([str(r.group), fmt(int(r.n_subjects)), fmt(int(r.n_crepitus)),
                     fmt(prevalence), fmt(interval)])
    return Table(("age group (years)", "subjects", "with crepitus", "prevalence",
                  "Wilson interval"), rows, (False, True, True, True, True))


def _nan(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _p_text(value: Any) -> str:
    from vag.cohort.association import p_text

    return "p –" if _nan(value) else p_text(float(value))


def _p(value: Any) -> str:
    from vag.cohort.association import format_p_value

    return "–" if _nan(value) else format_p_value(float(value))


def _tests_table(stats: Any) -> Table:
    """One row per test: name, statistic, p-value, what it says (or why not computed)."""
    rows = []
    for name, attr in (("chi-square across groups", "chi_square"),
                       ("exact test across groups", "exact"),
                       ("Cochran-Armitage trend", "trend"),
                       ("logistic regression on age", "logistic")):
        value = getattr(stats, attr, None)
        if value is None:
            continue
        if isinstance(value, str):
            rows.append([name, "–", "–", f"not computed: {value}"])
            continue
        rows.append([name, *_describe(attr, value)])
    return Table(("test", "statistic", "p-value", "details"), rows,
                 (False, True, True, False))


def _describe(attr: str, t: Any) -> list[str]:
    if attr == "chi_square":
        return [f"χ² = {t.statistic:.3g}, {t.dof} dof", _p(t.p_value),
                f"{t.n_groups} groups; smallest expected count {t.min_expected:.2g}"]
    if attr == "exact":
        extra = f"{t.method}, {t.n_groups} groups"
        if getattr(t, "odds_ratio", None) is not None:
            extra += f"; odds ratio {t.odds_ratio:.3g}"
        return ["–", _p(t.p_value), extra]
    if attr == "trend":
        return [f"z = {t.z:.3g}", _p(t.p_value),
                f"two-sided; one-sided for prevalence falling with age "
                f"{_p_text(t.p_decreasing)}; {t.n_groups} groups"]
    level = f"{100 * t.confidence_level:g} %"
    return [f"slope = {t.slope_per_year:.3g} /year", _p(t.p_value),
            f"{level} CI {t.slope_ci_low:.3g} to {t.slope_ci_high:.3g} per year; odds ratio "
            f"per decade {t.odds_ratio_per_decade:.3g} ({t.odds_ratio_ci_low:.3g} to "
            f"{t.odds_ratio_ci_high:.3g}); {t.n_subjects} subjects; {t.method}"]


def _sessions_table(table: pd.DataFrame, cohort_dir: Path) -> Table:
    """A row per session; the session links to its own report when it is in the batch."""
    columns = [c for c in _SESSION_HEADERS if c in table.columns]
    out = frame_table(table, columns=columns)
    rows = [list(r) for r in out.rows]
    if "session_file" in columns and "output_dir" in table.columns:
        at = columns.index("session_file")
        for row, sub in zip(rows, table["output_dir"], strict=True):
            if isinstance(sub, str) and sub and not Path(sub).is_absolute() \
                    and (cohort_dir / sub / "report.html").is_file():
                row[at] = Link(row[at], f"{Path(sub).as_posix()}/report.html")
    return Table([_SESSION_HEADERS[c] for c in out.columns], rows, out.numeric)
