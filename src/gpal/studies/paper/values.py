"""The reproduction's values, computed from ``results/gpal.duckdb``: every claim of
:mod:`gpal.studies.paper.claims` checked on our trials, and for a claim not reproduced its
measured cause; the truth-free convergence table; the facts of the run.

A claim not reproduced is recomputed (:mod:`gpal.studies.causes`) under the authors' script
definitions (``compat_metrics``: RMSE over unvisited cells, squared-step distance, their
convergence rule; docs/algorithm.md D3, D4, D10) in every combination, on the noiseless
twin of a noisy surface (D2), and against the bootstrap interval of our statistic over
our seeds.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from dataclasses import replace
from functools import partial

import duckdb
import pandas as pd

from gpal.database.read import DatabaseError
from gpal.studies.paper.claims import CLAIMS, DISTANCE, RMSE, SAMPLES
from gpal.studies.verdicts import (
    REPRODUCED,
    AuthorsOutcome,
    Claim,
    Config,
    Definitions,
    Design,
    Results,
    authors_outcome,
    explain,
    verdict_row,
)


def script_definitions() -> Definitions:
    """Our convergence metrics under every combination of the scripts' definitions
    (label -> our column -> the column holding it under them, in ``compat_metrics``):
    their convergence rule picks the index (D10), distance sums squared steps (D4), and
    RMSE is taken over the unvisited cells (D3). Simplest first: D4 alone is the scripts'
    squared-step distance at our convergence index, D10 alone our distance at theirs."""
    names = {
        "D3": "RMSE over the unvisited cells",
        "D4": "distance as summed squared steps",
        "D10": "the scripts' convergence rule",
    }
    distance = {
        (False, False): "distance_to_converge",
        (False, True): "distance_sq_at_converge",
        (True, False): "compat_distance_euclid",
        (True, True): "compat_distance",
    }
    rmse = {
        (False, False): "rmse_at_converge",
        (False, True): "rmse_unvisited_at_converge",
        (True, False): "compat_rmse_true",
        (True, True): "compat_rmse",
    }
    index = {"converged": "compat_converged", SAMPLES: "compat_samples"}
    index["fraction_to_converge"] = "compat_fraction"
    variants = []
    for size in (1, 2, 3):
        for chosen in itertools.combinations(("D3", "D4", "D10"), size):
            d3, d4, d10 = ("D3" in chosen), ("D4" in chosen), ("D10" in chosen)
            columns = {DISTANCE: distance[d10, d4], RMSE: rmse[d10, d3], **(index if d10 else {})}
            label_ = " + ".join(chosen) + f" ({'; '.join(names[d] for d in chosen)})"
            variants.append((label_, columns))
    return variants


#: Surfaces whose claims may be explained by the scripts' "noisy" runs that trained on
#: the noiseless truth (docs/algorithm.md D2): the noiseless twin stands in for them.
NOISELESS_TWINS = {"parabola_noisy": "parabola", "townsend_noisy": "townsend"}


def twin_designs(surface: str, results: Results) -> list[Design]:
    """The D2 re-check of a claim on a noisy surface, if its noiseless twin was run."""
    twin = NOISELESS_TWINS.get(surface)
    if twin is None or not results.has(twin):
        return []

    def on_twin(r: Results) -> Results:
        return r.with_twin(surface, twin)

    label_ = f"D2 (the scripts' noisy runs trained on the noiseless truth): on {twin}'s trials"
    return [Design(label_, transform=on_twin)]


def crop_facts(con: duckdb.DuckDBPyConnection) -> dict[str, str]:
    """Per raster surface, what rules its data out as a cause: the crop (cells and LAMP
    range, docs/algorithm.md "Lunar crop") and that the GP sees no elevation."""
    rows = con.execute(
        "SELECT surface, cells, truth_min, truth_max FROM surfaces WHERE field LIKE 'LAMP%'"
    ).fetchall()
    return {
        surface: (
            f"data: the crop holds {cells} cells, LAMP {low:.4f}-{high:.4f}; the 240 m DEM "
            "(the paper's 5 m one is not public) only places figures, the GP sees (x1, x2)"
        )
        for surface, cells, low, high in rows
    }


def seed_results(con: duckdb.DuckDBPyConnection, label: Callable[[Config], str]) -> Results:
    """Per-trial metrics, ours and under the scripts' definitions, of one database; the
    verdicts' text names a configuration by ``label``."""
    trials = con.execute(
        "SELECT * FROM metrics JOIN compat_metrics USING (surface, strategy, horizon, seed)"
    ).df()
    return Results(trials, label)


CLAIM_COLUMNS = ["surface", "claim", "paper", "ours", "verdict", "reason", "cause", "evidence"]
#: With a reference run, the authors' scripts' value follows ours.
REFERENCE_CLAIM_COLUMNS = [*CLAIM_COLUMNS[:4], "authors", *CLAIM_COLUMNS[4:]]


def evaluate(
    results: Results,
    facts: Mapping[str, str],
    authors: Results | None = None,
    choices: Results | None = None,
) -> pd.DataFrame:
    """One row per claim whose surface is in ``results`` (:func:`seed_results` of a
    database, with :func:`crop_facts` of it in ``facts``): claim, paper, ours, verdict,
    and for a claim not reproduced its cause and the computed figure behind it. With
    ``authors`` (the reference run's trials, :func:`seed_results` of its database) each
    claim also gets the authors' scripts' value and the reference causes decide first
    whose miss it is; a claim they reproduce and gpal does not is re-checked with the
    scripts' choices (:mod:`gpal.reference.choices`, on ``choices``: the trials of gpal's
    run with them, where it was built)."""
    definitions = script_definitions()
    by_label = dict(definitions)
    chosen_trials = choices if choices is not None else Results(results.trials.iloc[0:0])
    rows = []
    for claim in CLAIMS:
        if claim.surface != "all" and not results.has(claim.surface):
            continue
        designs = twin_designs(claim.surface, results)
        checked = facts.get(claim.surface, "")
        why = partial(explain, claim, results, definitions, designs, checked)
        theirs = None
        if authors is not None:
            theirs = authors_outcome(claim, authors, results, definitions)
            theirs = with_choice(claim, theirs, results, chosen_trials, by_label)
        verdict = verdict_row(claim.check(results), why, theirs)
        rows.append({"surface": claim.surface, "claim": claim.text, "paper": claim.paper} | verdict)
    columns = REFERENCE_CLAIM_COLUMNS if authors is not None else CLAIM_COLUMNS
    return pd.DataFrame(rows, columns=columns)


def with_choice(
    claim: Claim,
    theirs: AuthorsOutcome,
    results: Results,
    choices: Results,
    definitions: Mapping[str, Mapping[str, str]],
) -> AuthorsOutcome:
    """``theirs`` with the claim's check on gpal's trials with the scripts' choices, if
    the scripts reproduce it and it has a choice (:mod:`gpal.reference.choices`) whose
    trials are there; under the definition the scripts reproduced it under, so
    that the two compare like with like."""
    choice = claim.choice
    if choice is None or theirs.outcome.verdict != REPRODUCED:
        return theirs
    trials = choice.trials(results, choices)
    if trials is None:
        return theirs
    label = choice.label
    if theirs.definition:
        trials = trials.redefined(definitions[theirs.definition])
        label += f", under {theirs.definition}"
    return replace(theirs, choice=(label, claim.check(trials)))


TRUTH_FREE_SQL = """
SELECT surface,
       count(*) AS trials,
       avg(CASE WHEN loo_converged = converged THEN 1.0 ELSE 0.0 END) AS agreement,
       count(*) FILTER (WHERE converged) AS truth_converged,
       count(*) FILTER (WHERE loo_converged) AS loo_converged,
       median(loo_samples_to_converge - samples_to_converge)
           FILTER (WHERE converged AND loo_converged) AS median_lag_samples
FROM metrics GROUP BY surface ORDER BY surface
"""


def truth_free(con: duckdb.DuckDBPyConnection) -> pd.DataFrame:
    """How often the LOO-RMSE settling rule agrees with the truth-based verdict."""
    return con.execute(TRUTH_FREE_SQL).df()


def run_facts(con: duckdb.DuckDBPyConnection) -> dict[str, object]:
    """What produced the results: fit mode(s), trial count, commit(s), gpal version, and
    the date the database was built (so a report rebuilt from it is the same)."""

    trials = con.execute("SELECT fit_mode, git_commit, gpal_version FROM trials").df()
    tables = {row[0] for row in con.execute("SELECT table_name FROM duckdb_tables()").fetchall()}
    if "build" not in tables:
        raise DatabaseError(
            "the database has no build table (it predates gpal's current schema): "
            "rebuild it with `gpal build-db` (or `snakemake -j2`)"
        )
    (built,) = con.execute("SELECT max(built_utc) FROM build").fetchone()  # type: ignore[misc]
    commits = sorted({str(c) for c in trials.git_commit.dropna()})
    return {
        "fit_modes": ", ".join(sorted({str(m) for m in trials.fit_mode.dropna()})),
        "trials": len(trials),
        "commit": ", ".join(c[:12] for c in commits) or "unknown",
        "gpal_version": ", ".join(sorted({str(v) for v in trials.gpal_version.dropna()})),
        "date": built.strftime("%Y-%m-%d %H:%M UTC"),
    }
