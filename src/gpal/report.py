"""The reproduction report: the seed paper's claims beside what this pipeline measured.

Every claim below carries the paper's own wording and quoted values (the only things
typed by hand); every other number is computed from ``results/gpal.duckdb``. The verdict
rules are those of :mod:`gpal.checks`, applied the same way to every claim.

The reason column adds, where it explains a gap, the value under the authors' script
definitions (``compat_metrics``: RMSE over unvisited cells, squared-step distance, their
convergence rule; docs/algorithm.md D3, D4, D10). A claim not reproduced gets a measured
cause (:mod:`gpal.causes`): the claim recomputed under those definitions in every
combination, on the noiseless twin of a noisy surface (D2), and the bootstrap interval
of our statistic over our seeds.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd

from gpal.causes import CAUSES, Statistic, of_summaries
from gpal.checks import (
    NOT,
    NOT_RUN,
    PARTLY,
    REPRODUCED,
    Check,
    Claim,
    Config,
    Definitions,
    Design,
    NoStatistic,
    Outcome,
    Results,
    describe,
    explain,
    in_range,
    lowest,
    only,
    range_verdict,
    rates,
    ratio_range,
    share_verdict,
)
from gpal.database import DatabaseError, connect_read_only
from gpal.files import atomic_path, write_text
from gpal.pages import Part, markdown, render_html
from gpal.strategies import declared_configs

__all__ = ["CLAIMS", "NOT", "NOT_RUN", "PARTLY", "REPRODUCED", "SURFACE_TITLES", "range_verdict"]

BLIND: tuple[Config, ...] = declared_configs("spiral", "boustrophedon")
GPAL: tuple[Config, ...] = declared_configs("gpal")
EVERYONE: tuple[Config, ...] = (*BLIND, *GPAL)
NN, LOCAL, GLOBAL = GPAL
LABELS = {"1": "NN", "3": "local", "global": "global"}


def label(config: Config) -> str:
    strategy, horizon = config
    if strategy == "gpal":
        return f"GPAL {LABELS.get(horizon, horizon)}"
    return f"{strategy} {horizon} dx"


def noise_penalty(lo: float, hi: float) -> Check:
    """Median converged RMSE, noisy minus noiseless parabola, per GPAL horizon."""
    column = "rmse_at_converge"

    def check(r: Results) -> Outcome:
        deltas = np.asarray(
            [r.median("parabola_noisy", c, column) - r.median("parabola", c, column) for c in GPAL]
        )
        deltas = deltas[np.isfinite(deltas)]
        return Outcome(describe(deltas), range_verdict(deltas, lo, hi), "per GPAL horizon, medians")

    def statistic(r: Results) -> Statistic | NoStatistic:
        pairs = [
            (r.values("parabola_noisy", c, column), r.values("parabola", c, column)) for c in GPAL
        ]
        pairs = [(noisy, clean) for noisy, clean in pairs if noisy.size and clean.size]
        if not pairs:
            return "no GPAL horizon converged on both parabolas"
        what = "median over GPAL horizons of the noisy minus the noiseless median RMSE"
        samples = tuple(sample for pair in pairs for sample in pair)
        return Statistic(what, samples, of_summaries(median_of_pair_differences, "median"), lo, hi)

    return Check(check, statistic)


def median_of_pair_differences(summaries: list[np.ndarray]) -> np.ndarray:
    """The median of summaries[0] - summaries[1], summaries[2] - summaries[3], ..."""
    return np.median(np.stack(summaries[0::2]) - np.stack(summaries[1::2]), axis=0)


def identical_blind(surface: str) -> Check:
    """Science-blind trials of one configuration give the same metrics for every seed."""

    def check(r: Results) -> Outcome:
        hits = []
        for c in r.present(surface, BLIND):
            rows = r.rows(surface, c)
            hits.append(rows[["final_rmse", "distance_total"]].nunique().max() == 1)
        return Outcome(
            f"{sum(hits)} of {len(hits)} configurations identical across seeds",
            share_verdict(hits),
            "a fixed path on a noiseless surface gives the same data for every seed",
        )

    return Check(check)


TREND_COLUMNS = ("samples_to_converge", "distance_to_converge", "rmse_at_converge")


def horizon_trend() -> Check:
    """Per surface: GPAL NN beats local, and local beats global, in median samples,
    distance and RMSE until convergence."""

    def check(r: Results) -> Outcome:
        hits, notes = [], []
        for surface in sorted(r.trials.surface.unique()):
            for column in TREND_COLUMNS:
                med = [r.median(surface, c, column) for c in GPAL]
                if all(np.isfinite(med)):
                    hits.append(med[0] <= med[1] <= med[2])
                    if not hits[-1]:
                        notes.append(f"{surface}/{column.split('_')[0]}")
        ours = f"NN <= local <= global in {sum(hits)} of {len(hits)} (surface, metric) pairs"
        return Outcome(ours, share_verdict(hits), "fails: " + ", ".join(notes) if notes else "")

    def statistic(r: Results) -> Statistic | NoStatistic:
        samples = []
        for surface in sorted(r.trials.surface.unique()):
            for column in TREND_COLUMNS:
                triple = [r.values(surface, c, column) for c in GPAL]
                if all(v.size for v in triple):
                    samples += triple
        if not samples:
            return "no surface where every GPAL horizon converged"
        what = "share of (surface, metric) pairs with NN <= local <= global"
        return Statistic(what, tuple(samples), of_summaries(ordered_share, "median"), 1.0, 1.0)

    return Check(check, statistic)


def ordered_share(summaries: list[np.ndarray]) -> np.ndarray:
    """The share of consecutive triples (a, b, c) of summaries with a <= b <= c."""
    a, b, c = (np.stack(summaries[k::3]) for k in range(3))
    return np.mean((a <= b) & (b <= c), axis=0)


def gpal_vs_blind() -> Check:
    """GPAL configurations converge and find the minimum more often than science-blind."""

    def check(r: Results) -> Outcome:
        t = r.trials
        gp = t[t.strategy == "gpal"]
        blind = t[t.strategy.isin({"spiral", "boustrophedon"})]
        conv = (gp.converged.mean(), blind.converged.mean())
        found = (gp.found_minimum.mean(), blind.found_minimum.mean())
        hits = [conv[0] > conv[1], found[0] > found[1]]
        ours = (
            f"convergence GPAL {100 * conv[0]:.0f}% vs blind {100 * conv[1]:.0f}%; "
            f"minimum found GPAL {100 * found[0]:.0f}% vs blind {100 * found[1]:.0f}%"
        )
        return Outcome(ours, share_verdict(hits), "over all surfaces")

    return Check(check)


SAMPLES, DISTANCE, RMSE = "samples_to_converge", "distance_to_converge", "rmse_at_converge"
C_SAMPLES, C_DISTANCE, C_RMSE = "compat_samples", "compat_distance", "compat_rmse"

CLAIMS: tuple[Claim, ...] = (
    # noiseless parabola
    Claim("parabola", "All exploration strategies are able to converge.", "100 % of trials",
          rates("parabola", (*BLIND, *GPAL), 1.0)),
    Claim("parabola", "The local GPAL strategy needs between 54 – 107 samples to learn the surface "
          "well (12% - 24%).", "54-107 samples", in_range("parabola", LOCAL, SAMPLES, 54, 107,
                                                           compat=C_SAMPLES)),
    Claim("parabola", "The GPAL local strategy travels less distance (1 – 1.95 km) than any other "
          "strategy", "1-1.95 km", in_range("parabola", LOCAL, DISTANCE, 1.0, 1.95,
                                           compat=C_DISTANCE, unit=" km")),
    Claim("parabola", "... travels less distance ... than any other strategy", "lowest distance",
          lowest("parabola", LOCAL, DISTANCE, (*BLIND, *GPAL), compat=C_DISTANCE)),
    Claim("parabola", "The GPAL local strategy consistently converges to less RMS error (0.011 – "
          "0.024)", "0.011-0.024", in_range("parabola", LOCAL, RMSE, 0.011, 0.024, compat=C_RMSE)),
    Claim("parabola", "... converges to less RMS error ... than any other strategy", "lowest RMSE",
          lowest("parabola", LOCAL, RMSE, (*BLIND, *GPAL), compat=C_RMSE)),
    Claim("parabola", "All strategies can precisely locate the global minimum.", "100 % of trials",
          rates("parabola", (*BLIND, *GPAL), 1.0, column="found_minimum")),
    Claim("parabola", "The spiral and Boustrephedon strategies result in identical models (no "
          "variance in box-whisker plots)", "identical across trials", identical_blind("parabola")),
    # noisy parabola
    Claim("parabola_noisy", "the GPAL strategies converge at significantly less samples than the "
          "naïve spiral and Boustrephedon 1Δx strategy", "GPAL < 1 dx",
          lowest("parabola_noisy", LOCAL, SAMPLES, (("spiral", "1"), ("boustrophedon", "1")),
                 compat=C_SAMPLES)),
    Claim("parabola_noisy", "but at a similar number of samples than the 2Δx strategies",
          "similar (read as 75-125 %)",
          ratio_range("parabola_noisy", LOCAL, (("spiral", "2"), ("boustrophedon", "2")), SAMPLES,
                      75, 125)),
    Claim("parabola_noisy", "the increase in error from the noiseless to noisy converged RMS error "
          "only raised 0.04", "+0.04 (read as 0.02-0.06)", noise_penalty(0.02, 0.06)),
    Claim("parabola_noisy", "All strategies can precisely locate the global minimum.",
          "100 % of trials", rates("parabola_noisy", (*BLIND, *GPAL), 1.0, column="found_minimum")),
    # noiseless Townsend
    Claim("townsend", "Only the GPAL local exploration strategy converged in 100% of the trials.",
          "local 100 %, others < 100 %", only("townsend", (LOCAL,), EVERYONE)),
    Claim("townsend", "The global GPAL exploration strategy never converged.", "0 %",
          rates("townsend", (GLOBAL,), 0.0)),
    Claim("townsend", "Spiral and Boustrephedon converge in the 2Δx trial", "2 dx converge",
          rates("townsend", (("spiral", "2"), ("boustrophedon", "2")), 1.0)),
    Claim("townsend", "... converge in the 2Δx trial (the other science-blind horizons do not)",
          "others 0 %", rates("townsend", [c for c in BLIND if c[1] != "2"], 0.0)),
    Claim("townsend", "GPAL local strategy converged after sampling 11 – 26% of the total samples",
          "11-26 %", in_range("townsend", LOCAL, "fraction_to_converge", 11, 26, scale=100,
                              unit="%")),
    Claim("townsend", "The GPAL local strategy only needed 21 – 51 % of the distance of the Spiral "
          "or Boustrephedon strategy.", "21-51 %",
          ratio_range("townsend", LOCAL, BLIND, DISTANCE, 21, 51)),
    Claim("townsend", "The converged RMS error of the local GPAL strategy is 25 – 136% more error "
          "than the Spiral and Boustrephedon strategies", "+25-136 %",
          ratio_range("townsend", LOCAL, BLIND, RMSE, 25, 136, minus_one=True)),
    # noisy Townsend
    Claim("townsend_noisy", "the GPAL local strategy consistently converges 100% of the time",
          "100 %", rates("townsend_noisy", (LOCAL,), 1.0)),
    Claim("townsend_noisy", "Only the local GPAL strategy can precisely locate the global minimum.",
          "only local",
          only("townsend_noisy", (LOCAL,), EVERYONE, column="found_minimum", full=False)),
    # lunar 3 km
    Claim("lunar_3km", "the NN strategy requires 35 – 66 samples (20% - 39%) to converge",
          "35-66 samples", in_range("lunar_3km", NN, SAMPLES, 35, 66, compat=C_SAMPLES)),
    Claim("lunar_3km", "The local strategy needs 52 – 76 samples (31% - 45%)", "52-76 samples",
          in_range("lunar_3km", LOCAL, SAMPLES, 52, 76, compat=C_SAMPLES)),
    Claim("lunar_3km", "The global strategy requires 48 – 70 samples (28% - 41%) to converge.",
          "48-70 samples", in_range("lunar_3km", GLOBAL, SAMPLES, 48, 70, compat=C_SAMPLES)),
    Claim("lunar_3km", "the NN horizon performed significantly better than the local strategy, "
          "reducing the distance necessary by (17% - 54%)", "17-54 % less",
          ratio_range("lunar_3km", NN, (LOCAL,), DISTANCE, -54, -17, minus_one=True)),
    Claim("lunar_3km", "the only science-blind method to converge is the spiral method for fine "
          "resolution maps (1Δx and 2Δx)", "spiral 1, 2 dx only",
          only("lunar_3km", (("spiral", "1"), ("spiral", "2"), *GPAL), EVERYONE, full=False)),
    Claim("lunar_3km", "the GPAL strategies can consistently identify the global minimum location, "
          "whereas the science-blind strategies cannot.", "GPAL yes, blind no",
          only("lunar_3km", GPAL, EVERYONE, column="found_minimum")),
    Claim("lunar_3km", "The NN strategy converged to RMS error values lower than the local "
          "strategy.", "NN < local", lowest("lunar_3km", NN, RMSE, (LOCAL,), compat=C_RMSE)),
    # lunar 6 km
    Claim("lunar_6km", "All GPAL strategies guaranteed convergence.", "100 %",
          rates("lunar_6km", GPAL, 1.0)),
    Claim("lunar_6km", "The NN strategy outperformed the other strategies in sampling",
          "NN fewest samples", lowest("lunar_6km", NN, SAMPLES, (*BLIND, *GPAL), compat=C_SAMPLES)),
    Claim("lunar_6km", "The NN strategy outperformed the other strategies in ... distance",
          "NN shortest distance",
          lowest("lunar_6km", NN, DISTANCE, (*BLIND, *GPAL), compat=C_DISTANCE)),
    Claim("lunar_6km", "The GPAL strategies needed less samples to converge than the naïve 1Δx "
          "strategies", "GPAL < 1 dx",
          lowest("lunar_6km", LOCAL, SAMPLES, (("spiral", "1"), ("boustrophedon", "1")))),
    Claim("lunar_6km", "The RMS error showed the NN strategy converged on the least amount of "
          "error", "NN lowest RMSE", lowest("lunar_6km", NN, RMSE, (*BLIND, *GPAL), compat=C_RMSE)),
    # conclusions
    Claim("all", "the smallest prediction and waypoint horizons yielded ... faster convergence, "
          "shorter traverse distances, and better model predictions.", "NN best, global worst",
          horizon_trend()),
    Claim("all", "the greedy GPAL exploration strategies offered more guarantees of RMS error "
          "convergence ... and consistent global minimum identification", "GPAL > blind",
          gpal_vs_blind()),
)  # fmt: skip


SURFACE_TITLES = {
    "parabola": "Noiseless parabola",
    "parabola_noisy": "Noisy parabola",
    "townsend": "Noiseless Townsend",
    "townsend_noisy": "Noisy Townsend",
    "lunar_3km": "Lunar crater, 3 km",
    "lunar_6km": "Lunar crater, 6 km",
    "all": "Conclusions (all surfaces)",
}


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


def seed_results(con: duckdb.DuckDBPyConnection) -> Results:
    """Per-trial metrics, ours and under the scripts' definitions, of one database."""
    trials = con.execute(
        "SELECT * FROM metrics JOIN compat_metrics USING (surface, strategy, horizon, seed)"
    ).df()
    return Results(trials, label)


CLAIM_COLUMNS = ["surface", "claim", "paper", "ours", "verdict", "reason", "cause", "evidence"]


def evaluate(con: duckdb.DuckDBPyConnection) -> pd.DataFrame:
    """One row per claim whose surface is in the database: claim, paper, ours, verdict,
    and for a claim not reproduced its cause and the computed figure behind it."""
    results = seed_results(con)
    definitions = script_definitions()
    facts = crop_facts(con)
    rows = []
    for claim in CLAIMS:
        if claim.surface != "all" and not results.has(claim.surface):
            continue
        outcome = claim.check(results)
        cause, evidence = "", ""
        if outcome.verdict in (PARTLY, NOT):
            found = explain(
                claim,
                results,
                definitions,
                twin_designs(claim.surface, results),
                facts.get(claim.surface, ""),
            )
            cause, evidence = found.kind, found.evidence
        rows.append(
            {
                "surface": claim.surface,
                "claim": claim.text,
                "paper": claim.paper,
                "ours": outcome.ours,
                "verdict": outcome.verdict,
                "reason": outcome.reason,
                "cause": cause,
                "evidence": evidence,
            }
        )
    return pd.DataFrame(rows, columns=CLAIM_COLUMNS)


def cause_line(claims: pd.DataFrame) -> str:
    """The headline's count of the causes among the claims not reproduced."""
    missed = claims[claims.verdict.isin((PARTLY, NOT))]
    counts = missed.cause.value_counts()
    listed = ", ".join(f"{cause} {counts.get(cause, 0)}" for cause in CAUSES)
    return f"Causes of the {len(missed)} claims not reproduced (measured, see the table): {listed}."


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


def headline(
    claims: pd.DataFrame,
    loo: pd.DataFrame,
    n_trials: int,
    fit_modes: str,
    unchecked: Sequence[str] = (),
) -> list[str]:
    """Four lines that summarise the report (regenerated with it); ``unchecked`` names
    the paper's surfaces this run has no trials of, whose claims are left out."""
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
    return [
        f"Of {len(claims)} checkable claims, {counts.get(REPRODUCED, 0)} reproduced, "
        f"{counts.get(PARTLY, 0)} partly, {counts.get(NOT, 0)} not "
        f"({n_trials} trials, GP fit mode {fit_modes}, no parameter tuned){left_out}.",
        cause_line(claims),
        f"Best reproduced: {SURFACE_TITLES.get(best, best)} "
        f"({100 * per_surface.get(best, 0):.0f}% of its claims); weakest: "
        f"{SURFACE_TITLES.get(worst, worst)} ({100 * per_surface.get(worst, 0):.0f}%).",
        f"Truth-free convergence (LOO RMSE, same settling rule) agrees with the truth-based "
        f"verdict in {100 * agreement:.0f}% of trials"
        + (f", settling a median {lag.median():+.0f} samples later." if len(lag) else "."),
    ]


#: How the report says "converged" and "best trial" (docs/algorithm.md "Metrics").
CONVERGED_TEXT = (
    "A trial *converged* when its global RMSE against the truth settled: from some model "
    "on, every later model's RMSE stays within a band of 2 % of (e0 - ef) around the final "
    "RMSE ef, for at least min_settled models (default 10) before the budget ran out, and "
    "e0 > ef. Samples, distance and RMSE until convergence are those of the first settled "
    "model; a trial that never settled has none."
)
#: How the report says why a claim is not reproduced (src/gpal/causes.py).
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
BEST_TRIAL_TEXT = (
    "The *best trial* of a strategy on a surface (example figures, animations) is a "
    "converged one if any converged, with the lowest RMSE upon convergence (else the "
    "lowest final RMSE), ties broken by the smaller horizon, then the smaller seed."
)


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


def write_report(
    database: Path,
    out_md: Path,
    out_csv: Path,
    out_headline: Path,
    out_html: Path | None = None,
    out_facts: Path | None = None,
) -> None:
    """Write the Markdown report, its CSV twin and the four-line headline; with
    ``out_html`` the same report as a self-contained HTML page (for ``snakemake
    --report``), with ``out_facts`` the run's facts as JSON (for the report's landing
    text)."""

    with connect_read_only(database) as con:
        claims = evaluate(con)
        loo = truth_free(con)
        trials = con.execute("SELECT surface, fit_mode FROM trials").df()
        facts = run_facts(con)
    n_trials = len(trials)
    modes = ", ".join(map(str, trials.fit_mode.drop_duplicates()))
    run_surfaces = set(trials.surface)
    unchecked = [s for s in SURFACE_TITLES if s != "all" and s not in run_surfaces]
    lines = headline(claims, loo, n_trials, modes, unchecked)
    parts = [
        Part("h1", "Reproduction report"),
        Part(
            "p",
            f"Generated by `snakemake reproduction` from `{database}`: {n_trials} trials, "
            f"GP fit mode {modes}, commit {facts['commit']}, database built {facts['date']}."
            " Every number below is computed from the database; only the paper's quoted "
            "values (column *paper*, with the paper's wording in *claim*) are typed. Verdict "
            "rules: see `src/gpal/checks.py`.",
        ),
        Part("ul", lines),
        Part("p", CONVERGED_TEXT),
        Part("p", CAUSE_TEXT),
    ]
    for surface, title in SURFACE_TITLES.items():
        section = claims[claims.surface == surface].drop(columns="surface")
        if section.empty:
            continue
        parts += [Part("h2", title), Part("table", section)]
        if surface != "all":
            parts.append(Part("img", f"figures/{surface}_learning_curves.png"))
    parts += [
        Part("h2", "Can model error converge without a true reference model?"),
        Part(
            "p",
            "The settling rule applied to the leave-one-out RMSE (computed from the GP alone) "
            "against the rule applied to the true RMSE, per surface:",
        ),
        Part("table", loo),
    ]
    write_text(out_md, markdown(parts))
    if out_html is not None:
        write_text(out_html, render_html(parts, "Reproduction report", Path(out_md).parent))
    if out_facts is not None:
        write_text(out_facts, json.dumps(facts, indent=2, sort_keys=True) + "\n")
    with atomic_path(out_csv) as tmp:
        claims.to_csv(tmp, index=False)
    write_text(out_headline, "\n".join(lines) + "\n")


def replace_block(readme: Path, block: str, lines: Sequence[str]) -> None:
    """Replace the README block between ``<!-- {block}:start -->`` and ``<!-- {block}:end -->``
    with ``lines``, one bullet each (one README holds several generated blocks)."""
    start, end = f"<!-- {block}:start -->", f"<!-- {block}:end -->"
    text = readme.read_text()
    if start not in text or end not in text:
        raise ValueError(f"{readme} has no {start} ... {end} block: add one")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    body = "".join(f"- {line}\n" for line in lines if line)
    write_text(readme, f"{head}{start}\n{body}{end}{tail}")


def update_readme(readme: Path, headline_file: Path, block: str = "headline") -> None:
    """The README block ``block`` from a headline file (one line per bullet)."""
    replace_block(readme, block, headline_file.read_text().splitlines())
