"""The reproduction report: the seed paper's claims beside what this pipeline measured,
written as Markdown, a self-contained HTML page, a CSV table and a four-line headline.

The claims and their quoted values are :mod:`gpal.studies.paper.claims` (the only things
typed by hand); every other number is computed from ``results/gpal.duckdb`` by
:mod:`gpal.studies.paper.values`. The verdict rules are those of
:mod:`gpal.studies.verdicts`, applied the same way to every claim; a claim not reproduced
gets a measured cause (:mod:`gpal.studies.causes`).
"""

from __future__ import annotations

import json
import textwrap
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from gpal.database.metrics import MIN_SETTLED
from gpal.database.read import connect_read_only
from gpal.figures.formats import DEFAULT_FORMAT
from gpal.files import write_texts
from gpal.reference.compare import comparison_parts, side_by_side, speed_parts
from gpal.reference.speed import cpu_per_sample, speed_table
from gpal.studies.causes import CAUSES, REFERENCE_CAUSES
from gpal.studies.pages import Part, markdown, render_html
from gpal.studies.paper.claims import DISTANCE, GPAL, RMSE, SAMPLES, SURFACE_TITLES
from gpal.studies.paper.values import crop_facts, evaluate, run_facts, seed_results, truth_free
from gpal.studies.verdicts import NOT, NOT_RUN, PARTLY, REPRODUCED, Config, reference_line

LABELS = {"1": "NN", "3": "local", "global": "global"}


def label(config: Config) -> str:
    strategy, horizon = config
    if strategy == "gpal":
        return f"GPAL {LABELS.get(horizon, horizon)}"
    return f"{strategy} {horizon} dx"


def cause_line(claims: pd.DataFrame, reference: bool = False) -> str:
    """The headline's count of the causes among the claims not reproduced (with a
    reference run, the reference causes first)."""
    missed = claims[claims.verdict.isin((PARTLY, NOT))]
    counts = missed.cause.value_counts()
    causes = (*REFERENCE_CAUSES, *CAUSES) if reference else CAUSES
    listed = ", ".join(f"{cause} {counts.get(cause, 0)}" for cause in causes)
    return f"Causes of the {len(missed)} claims not reproduced (measured, see the table): {listed}."


def headline(
    claims: pd.DataFrame,
    loo: pd.DataFrame,
    n_trials: int,
    fit_modes: str,
    unchecked: Sequence[str] = (),
    authors_trials: int = 0,
) -> list[str]:
    """Four lines that summarise the report (regenerated with it); ``unchecked`` names
    the paper's surfaces this run has no trials of, whose claims are left out. With a
    reference run (``authors_trials`` trials of the authors' scripts) a fifth says how
    many misses the scripts share."""
    claims = claims[claims.verdict != NOT_RUN]
    left_out = (
        f"; claims on {', '.join(unchecked)} not checked: no trials in this run"
        if unchecked
        else ""
    )
    counts = claims.verdict.value_counts()
    per_surface = (
        claims[claims.surface != "all"]
        .groupby("surface")
        .verdict.apply(lambda v: (v == REPRODUCED).mean())
    )
    best = per_surface.idxmax() if len(per_surface) else "none"
    worst = per_surface.idxmin() if len(per_surface) else "none"
    agreement = float((loo.agreement * loo.trials).sum() / loo.trials.sum()) if len(loo) else 0
    lag = loo.median_lag_samples.dropna()
    missed = claims[claims.verdict.isin((PARTLY, NOT))]
    reference = [reference_line(missed, authors_trials)] if authors_trials else []
    return [
        f"Of {len(claims)} checkable claims, {counts.get(REPRODUCED, 0)} reproduced, "
        f"{counts.get(PARTLY, 0)} partly, {counts.get(NOT, 0)} not "
        f"({n_trials} trials, GP fit mode {fit_modes}, no parameter tuned){left_out}.",
        cause_line(claims, reference=bool(authors_trials)),
        *reference,
        f"Best reproduced: {SURFACE_TITLES.get(best, best)} "
        f"({100 * per_surface.get(best, 0):.0f}% of its claims); weakest: "
        f"{SURFACE_TITLES.get(worst, worst)} ({100 * per_surface.get(worst, 0):.0f}%).",
        f"Truth-free convergence (LOO RMSE, same settling rule) agrees with the truth-based "
        f"verdict in {100 * agreement:.0f}% of trials"
        + (f", settling a median {lag.median():+.0f} samples later." if len(lag) else "."),
    ]


#: How the report says "converged" (docs/algorithm.md "Metrics").
CONVERGED_TEXT = (
    "A trial *converged* when its global RMSE against the truth settled: from some model "
    "on, every later model's RMSE stays within a band of 2 % of (e0 - ef) around the final "
    f"RMSE ef, for at least min_settled models (default {MIN_SETTLED}) before the budget ran "
    "out, and "
    "e0 > ef. Samples, distance and RMSE until convergence are those of the first settled "
    "model; a trial that never settled has none."
)
#: How the report says why a claim is not reproduced (src/gpal/studies/causes.py).
CAUSE_TEXT = (
    "A claim not reproduced (*partly* or *not*) gets a *cause*, the first of these that a "
    "figure computed from this database supports (column *evidence*): *definition*, the "
    "claim recomputed under the authors' script definitions (D3 unvisited-cell RMSE, D4 "
    "squared-step distance, D10 their convergence rule, alone and combined; "
    "docs/algorithm.md) is reproduced; *design*, it is reproduced under a documented "
    "difference of data or design (D2: the noiseless twin's trials for a noisy surface); "
    "*spread*, the paper's value lies inside the bootstrap 95 % interval of our statistic "
    "over our seeds (never claimed for a sample of fewer than 3 distinct values, nor for "
    "a rate of yes/no outcomes), so with the paper's 2 and 6 trials the claim cannot be "
    "told apart from ours; *unexplained*, none of these (the evidence says what was "
    "checked). No verdict is changed by its cause."
)


#: How the report says what the authors' scripts column is (docs/reference.md).
REFERENCE_TEXT = (
    "Column *authors* holds the same check computed by the same code on the trials of the "
    "authors' own GP script (xfyna/AL-BNN-GP, its BNN half cut), run here on the same "
    "surfaces and seeds (target `reference`), under our definitions and, where that "
    "misses, under each of the scripts' own; *not run* where the claim compares "
    "configurations or surfaces the script was not run on. Where it was run, it decides "
    "first whose miss it is: *reference*, the scripts miss the claim too (the paper is not "
    "supported by its own code); *definition*, both reproduce it under the same one of the "
    "scripts' definitions; *departure*, the scripts reproduce it and so does gpal with the "
    "scripts' choices on the documented departures it depends on (gpal's run of "
    "`workflow/config_scripts_choices.yaml`); *gpal differs*, the scripts reproduce it and "
    "gpal does not."
)


#: Characters of a claim's evidence the report's tables show (its CSV holds all of it).
EVIDENCE_CHARS = 100


def short_evidence(evidence: str) -> str:
    """The evidence as a table of the page shows it: its first :data:`EVIDENCE_CHARS`
    characters, cut at a word and marked with " …" when cut."""
    return textwrap.shorten(evidence, EVIDENCE_CHARS, placeholder=" …") if evidence else ""


def evidence_text(table: str) -> str:
    """The page's note that the evidence is shortened, naming the CSV that holds it."""
    return (
        f"Column *evidence* shows the first {EVIDENCE_CHARS} characters of what was "
        f"computed; `{table}` holds it in full."
    )


def write_report(
    database: Path,
    out_md: Path,
    out_csv: Path,
    out_headline: Path,
    out_html: Path | None = None,
    out_facts: Path | None = None,
    reference: Path | None = None,
    figures: bool = True,
    choices: Path | None = None,
    figure_format: str = DEFAULT_FORMAT,
) -> None:
    """Write the Markdown report, its CSV twin and the four-line headline; with
    ``out_html`` the same report as a self-contained HTML page (for ``snakemake
    --report``), with ``out_facts`` the run's facts as JSON (for the report's landing
    text). With ``reference`` (the database of the seed paper's script run on the same
    design, target ``reference``) every claim gets the *authors' scripts* column and the
    reference causes, and each surface both ran a side-by-side table and the CPU time
    per sample of both; with ``choices`` (the database of gpal's run with the scripts'
    choices) a claim only the scripts reproduce is re-checked with them. ``figures`` shows
    each surface's learning curves, read from ``figures/`` beside ``out_md`` in format
    ``figure_format`` (:data:`gpal.figures.formats.FIGURE_FORMATS`). The outputs
    are written as one set (:func:`gpal.files.write_texts`): an interrupted report leaves
    the previous one whole, never a page newer than its table."""

    with connect_read_only(database) as con:
        results = seed_results(con, label)
        crops = crop_facts(con)
        loo = truth_free(con)
        trials = con.execute("SELECT surface, fit_mode FROM trials").df()
        facts = run_facts(con)
        ours = cpu_per_sample(con) if reference is not None else None
    authors, compared, speed = None, {}, None
    if reference is not None:
        with connect_read_only(reference) as con:
            authors = seed_results(con, label)
            speed = speed_table(ours, cpu_per_sample(con), label, GPAL)
        compared = side_by_side(results, authors, (SAMPLES, DISTANCE, RMSE), label, GPAL)
    chosen = None
    if choices is not None:
        with connect_read_only(choices) as con:
            chosen = seed_results(con, label)
    claims = evaluate(results, crops, authors, chosen)
    n_trials = len(trials)
    modes = ", ".join(map(str, trials.fit_mode.drop_duplicates()))
    run_surfaces = set(trials.surface)
    unchecked = [s for s in SURFACE_TITLES if s != "all" and s not in run_surfaces]
    authors_trials = len(authors.trials) if authors is not None else 0
    lines = headline(claims, loo, n_trials, modes, unchecked, authors_trials)
    source = (
        f"`{database}`"
        + (f" and, for the authors' scripts, `{reference}`" if reference else "")
        + (f" and, for gpal with the scripts' choices, `{choices}`" if choices else "")
    )
    parts = [
        Part("h1", "Reproduction report"),
        Part(
            "p",
            f"Generated from {source}: {n_trials} trials, "
            f"GP fit mode {modes}, commit {facts['commit']}, database built {facts['date']}."
            " Every number below is computed from the database; only the paper's quoted "
            "values (column *paper*, with the paper's wording in *claim*) are typed. Verdict "
            "rules: see `src/gpal/studies/verdicts.py`.",
        ),
        Part("ul", lines),
        Part("p", CONVERGED_TEXT),
        Part("p", CAUSE_TEXT),
        Part("p", evidence_text(Path(out_csv).name)),
    ]
    if reference is not None:
        parts.append(Part("p", REFERENCE_TEXT))
    for surface, title in SURFACE_TITLES.items():
        section = claims[claims.surface == surface].drop(columns="surface")
        section = section.assign(evidence=section.evidence.map(short_evidence))
        if section.empty:
            continue
        parts += [Part("h2", title), Part("table", section)]
        if figures and surface != "all":
            parts.append(Part("img", f"figures/{surface}_learning_curves.{figure_format}"))
        parts += comparison_parts(surface, compared)
    parts += speed_parts(speed)
    parts += [
        Part("h2", "Can model error converge without a true reference model?"),
        Part(
            "p",
            "The settling rule applied to the leave-one-out RMSE (computed from the GP alone) "
            "against the rule applied to the true RMSE, per surface:",
        ),
        Part("table", loo),
    ]
    outputs = {
        out_md: markdown(parts),
        out_csv: claims.to_csv(index=False),
        out_headline: "\n".join(lines) + "\n",
    }
    if out_html is not None:
        outputs[out_html] = render_html(parts, "Reproduction report", Path(out_md).parent)
    if out_facts is not None:
        outputs[out_facts] = json.dumps(facts, indent=2, sort_keys=True) + "\n"
    write_texts(outputs)
