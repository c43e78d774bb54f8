"""The follow-up study's section: its metrics tables, its figures and its stated findings
(:mod:`gpal.studies.followup.claims`) checked on the database.

The tables give the means of its per-trial metrics (the view ``followup_metrics``,
``sql/followup.sql``) per policy and surface (its Tables IV-VI), the figures mean NRMSE
against mean samples and mean distance (its Figs. 6-7, :mod:`gpal.studies.followup.figures`).
Each finding is checked on the means, and a finding not reproduced gets a measured
cause (:mod:`gpal.studies.causes`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path

import duckdb
import pandas as pd

from gpal.database.read import connect_read_only
from gpal.files import write_csv, write_text
from gpal.reference.compare import comparison_parts, side_by_side, speed_parts
from gpal.reference.speed import cpu_per_sample, speed_table
from gpal.strategies.horizons import horizon_key
from gpal.studies.causes import CAUSES, REFERENCE_CAUSES
from gpal.studies.followup.claims import FINDINGS, METRICS, POLICIES, SQUARED_STEP, label
from gpal.studies.pages import Part, markdown, render_html
from gpal.studies.verdicts import (
    NOT,
    NOT_RUN,
    PARTLY,
    REPRODUCED,
    Results,
    authors_outcome,
    explain,
    reference_line,
    verdict_row,
)


def followup_results(con: duckdb.DuckDBPyConnection) -> Results:
    """The follow-up's per-trial metrics of one database."""
    trials = con.execute("SELECT * FROM followup_metrics").df()
    trials["horizon"] = trials["horizon"].astype(str)
    return Results(trials, label)


FINDING_COLUMNS = ["finding", "paper", "ours", "verdict", "reason", "cause", "evidence"]
#: With a reference run, the authors' scripts' value follows ours.
REFERENCE_FINDING_COLUMNS = [*FINDING_COLUMNS[:3], "authors", *FINDING_COLUMNS[3:]]


def evaluate(results: Results, authors: Results | None = None) -> pd.DataFrame:
    """One row per finding: ours, the authors' scripts' (the same check on ``authors``,
    the reference run's trials; "not run" without one), verdict, and for a miss its
    cause and evidence."""
    rows = []
    for claim in FINDINGS:
        theirs = (
            authors_outcome(claim, authors, results, SQUARED_STEP) if authors is not None else None
        )
        why = partial(explain, claim, results, SQUARED_STEP)
        verdict = verdict_row(claim.check(results), why, theirs)
        rows.append({"finding": claim.text, "paper": claim.paper, **verdict})
    return pd.DataFrame(
        rows, columns=REFERENCE_FINDING_COLUMNS if authors is not None else FINDING_COLUMNS
    )


# --- tables and the section ----------------------------------------------------------

MEANS_SQL = f"""
SELECT surface, strategy, horizon, count(*) AS trials,
       {", ".join(f"avg({m}) AS {m}" for m in METRICS)}
FROM followup_metrics
GROUP BY surface, strategy, horizon
"""


def mean_tables(con: duckdb.DuckDBPyConnection) -> dict[str, pd.DataFrame]:
    """Per surface, the mean of every metric per policy (the follow-up's Tables IV-VI):
    the follow-up's policies in its order, then any other configuration of the run."""
    means = con.execute(MEANS_SQL).df()
    means["horizon"] = means["horizon"].astype(str)
    order = {c: k for k, c in enumerate(POLICIES)}
    tables = {}
    for surface, group in means.groupby("surface", sort=True):
        configs = list(zip(group.strategy, group.horizon, strict=True))
        group = group.assign(
            policy=[label(c) for c in configs],
            rank=[(order.get(c, len(order)), c[0], horizon_key(c[1])) for c in configs],
        )
        group = group.sort_values("rank")
        tables[str(surface)] = group[["policy", "trials", *METRICS]].reset_index(drop=True)
    return tables


def headline(
    findings: pd.DataFrame, n_trials: int, surfaces: Sequence[str], authors_trials: int = 0
) -> list[str]:
    """The lines that summarise the section: verdict counts, causes of the misses, and
    with a reference run how many misses the authors' own scripts share."""
    checked = findings[findings.verdict != NOT_RUN]
    counts = checked.verdict.value_counts()
    missed = checked[checked.verdict.isin((PARTLY, NOT))]
    causes = missed.cause.value_counts()
    listed = (*REFERENCE_CAUSES, *CAUSES) if authors_trials else CAUSES
    lines = [
        f"Follow-up study (arXiv 2411.00137): of {len(checked)} checkable findings, "
        f"{counts.get(REPRODUCED, 0)} reproduced, {counts.get(PARTLY, 0)} partly, "
        f"{counts.get(NOT, 0)} not ({n_trials} trials on {', '.join(surfaces) or 'no surface'}).",
        f"Causes of the {len(missed)} findings not reproduced: "
        + ", ".join(f"{cause} {causes.get(cause, 0)}" for cause in listed)
        + ".",
    ]
    if authors_trials:
        lines.append(reference_line(missed, authors_trials))
    return lines


INTRO = (
    "The follow-up's design run through this pipeline: distance-constrained variance "
    "(`gpal_jump` at 1, 2, 3, 5, 7 and 10 dx), conventional variance (`gpal_jump` "
    "global) and distance-normalized variance (`gpal_norm`, sigma(r) / ||r - p|| over the "
    "unvisited cells). Metrics per trial (view `followup_metrics`): e_c = e_f + 0.02 "
    "(e_0 - e_f); e_n = e_c / (y_max - y_min); i_c = samples at argmin |e_i - e_c| over "
    "the budget; d_c = distance travelled until then over the grid's side (Euclidean "
    "steps; d_c_sq with the scripts' squared steps); e_dc = e_n d_c; e_ic = e_n i_c. "
    "The tables give means over trials, as the follow-up's Tables IV-VI do."
)


#: The metrics the side-by-side tables compare (the follow-up's, Euclidean and squared).
COMPARED = ("e_c", "e_n", "i_c", "d_c", "d_c_sq")


def write_followup(
    database: Path,
    out_md: Path,
    out_csv: Path,
    out_headline: Path,
    out_html: Path | None = None,
    figures: Mapping[str, Path] | None = None,
    reference: Path | None = None,
) -> None:
    """Write the section (Markdown, and HTML for ``snakemake --report``), its findings as
    CSV and its headline; ``figures`` (surface -> figure file) are shown under each
    surface's table. With ``reference`` (the database of the authors' scripts run on the
    same design, target ``reference``) every finding gets the *authors' scripts* column
    and the reference causes, and each surface a side-by-side table."""
    with connect_read_only(database) as con:
        results = followup_results(con)
        tables = mean_tables(con)
        n_trials = int(con.execute("SELECT count(*) FROM followup_metrics").fetchone()[0])  # type: ignore[index]
        ours = cpu_per_sample(con) if reference is not None else None
    authors, speed = None, None
    if reference is not None:
        with connect_read_only(reference) as con:
            authors = followup_results(con)
            speed = speed_table(ours, cpu_per_sample(con), label, POLICIES)
    findings = evaluate(results, authors)
    lines = headline(findings, n_trials, list(tables), len(authors.trials) if authors else 0)
    source = f"`{database}`" + (
        f" and, for the authors' scripts, `{reference}`" if reference else ""
    )
    parts = [
        Part("h1", "Follow-up study: cost-aware query policies"),
        Part("p", f"Generated from {source}. {INTRO}"),
        Part("ul", lines),
        Part("h2", "Stated findings"),
        Part("table", findings),
    ]
    compared = (
        side_by_side(results, authors, COMPARED, label, POLICIES) if authors is not None else {}
    )
    for surface, table in tables.items():
        parts += [Part("h2", f"Means per policy: {surface}"), Part("table", table)]
        if figures and surface in figures:
            parts.append(Part("img", os.path.relpath(figures[surface], Path(out_md).parent)))
        parts += comparison_parts(surface, compared)
    parts += speed_parts(speed)
    write_text(out_md, markdown(parts))
    if out_html is not None:
        write_text(out_html, render_html(parts, "Follow-up study", Path(out_md).parent))
    write_csv(findings, out_csv)
    write_text(out_headline, "\n".join(lines) + "\n")
