"""What every column of the study database means, in one place.

The database build writes each description into the database itself (``COMMENT ON``),
so ``SELECT table_name, column_name, comment FROM duckdb_columns()`` answers from any
copy of it; results/README.md and docs/database.md render the same text
(:func:`column_lines`). The trace columns are described once, in
:data:`gpal.traces.schema.COLUMN_DOCS`; ``traces`` and the ``trace_files`` view take
theirs from there.
"""

from __future__ import annotations

import duckdb

from gpal.traces.schema import COLUMN_DOCS

#: A trial's key columns, in every per-trial table.
KEYS = {name: COLUMN_DOCS[name] for name in ("surface", "strategy", "horizon", "seed")}
#: The key a combined database of both implementations adds (``gpal combine-db``).
IMPLEMENTATION = "gpal, or authors for a trace of the authors' scripts (docs/reference.md)"
#: How the metrics that depend on the settling rule say so.
_SETTLED = "by the settling rule (docs/algorithm.md, Metrics); null if it never settled"

#: Table or view -> (what one row is, column -> description), in the database's order.
TABLES: dict[str, tuple[str, dict[str, str]]] = {
    "traces": ("one row per sample of every trial, copied from the trace files", COLUMN_DOCS),
    "trace_files": (
        "a view that reads the trace files themselves, by their absolute paths at build time",
        COLUMN_DOCS,
    ),
    "trials": (
        "one row per trial: its settings and provenance, from the trace file's metadata",
        {
            **KEYS,
            "implementation": IMPLEMENTATION,
            "fit_mode": "GP fit mode of the trial (fast or paper, docs/fit_modes.md)",
            "fit_settings": "the fit's settings (schedule, optimiser), as the trial ran them",
            "base_seed": "the study's base seed, from which every random stream is derived",
            "n0": "samples of the initial random walk before the first model",
            "budget_fraction": "the budget as a fraction of the surface's cells",
            "variance_stop": "the variance threshold that may end the trial early (null: none)",
            "stop_rule": "the truth-free stopping rule that may end the trial early (null: none)",
            "loop_cpu_seconds": "CPU seconds of the trial loop (a measurement, not a result)",
            "gpal_version": "the gpal version that ran the trial",
            "git_commit": "the git commit of gpal that ran the trial (null outside a checkout)",
            "path": "the trace file, as the build was given it",
            "budget": "the trial's sample budget, walk included",
        },
    ),
    "metrics": (
        "one row per trial: its convergence and summary metrics (gpal.database.metrics)",
        {
            **KEYS,
            "samples_total": "samples the trial took (its trace's rows)",
            "distance_total": "distance travelled over the whole trial (km, Euclidean steps)",
            "models": "GP models fitted (samples from the n0-th on)",
            "converged": "whether the global RMSE settled (docs/algorithm.md, Metrics)",
            "settle_index": "index among the trial's models of the first settled one, " + _SETTLED,
            "samples_to_converge": "samples until the model settled, " + _SETTLED,
            "fraction_to_converge": "samples_to_converge over the surface's cells",
            "distance_to_converge": "distance travelled until the model settled (km), " + _SETTLED,
            "rmse_at_converge": "global RMSE against the truth when the model settled, " + _SETTLED,
            "nrmse_at_converge": "rmse_at_converge over the range of the surface's truth",
            "e_c": "the settling band's top: final RMSE plus 2 % of (e0 - ef)",
            "e0": "the first model's global RMSE",
            "ef": "the last model's global RMSE",
            "e0_over_ef": "e0 / ef: how much the model improved",
            "final_rmse": "the last model's global RMSE against the truth (= ef)",
            "final_nrmse": "final_rmse over the range of the surface's truth",
            "min_error": "distance (km) from the last model's predicted minimum to the truth's",
            "found_minimum": "whether min_error is within the tolerance of the paper's claim",
            "loo_converged": "whether the truth-free leave-one-out RMSE settled by the same rule",
            "loo_samples_to_converge": "samples until the leave-one-out RMSE settled (null: never)",
            "loo_distance_to_converge": "distance (km) until the leave-one-out RMSE settled",
        },
    ),
    "summary": (
        "one row per surface, strategy and horizon: counts, rates, median and quartiles",
        {
            "surface": KEYS["surface"],
            "strategy": KEYS["strategy"],
            "horizon": KEYS["horizon"],
            "trials": "trials of the configuration",
            "distinct_runs": "trials that differ in final RMSE or distance (1: identical runs)",
            "converged_trials": "trials whose model settled",
            "convergence_rate": "converged_trials / trials",
            **{
                f"{stem}_{stat}": f"{word} of {what}"
                for stem, what in (
                    ("samples", "samples_to_converge over converged trials"),
                    ("distance", "distance_to_converge over converged trials (km)"),
                    ("rmse", "rmse_at_converge over converged trials"),
                    ("final_rmse", "final_rmse"),
                    ("e0_over_ef", "e0_over_ef"),
                    ("min_error", "min_error (km)"),
                )
                for stat, word in (
                    ("median", "median"),
                    ("q25", "25th percentile"),
                    ("q75", "75th percentile"),
                )
            },
            "fraction_median": "median of fraction_to_converge over converged trials",
            "found_minimum_rate": "share of trials that found the truth's minimum",
            "loo_agreement_rate": "share of trials whose leave-one-out verdict matches the truth's",
        },
    ),
    "compat_metrics": (
        "one row per trial: the authors' scripts' metrics recomputed from its trace (D3, D4, D10)",
        {
            **KEYS,
            "compat_converged": "whether the scripts' convergence rule (D10) settles",
            "compat_samples": "samples until the scripts' rule settles (null: never)",
            "compat_distance": "squared-step distance (D4) until the scripts' rule settles",
            "compat_rmse": "unvisited-cell RMSE (D3) when the scripts' rule settles",
            "compat_fraction": "compat_samples over the surface's cells",
            "compat_distance_euclid": "Euclidean distance (km) until the scripts' rule settles",
            "compat_rmse_true": "global RMSE against the truth when the scripts' rule settles",
            "distance_sq_at_converge": "squared-step distance (D4) until gpal's rule settles",
            "rmse_unvisited_at_converge": "unvisited-cell RMSE (D3) when gpal's rule settles",
        },
    ),
    "followup_metrics": (
        "a view, one row per trial: the follow-up study's metrics (its Eqs., sql/followup.sql)",
        {
            **KEYS,
            "budget": "the trial's sample budget (trials.budget)",
            "e_0": "the first model's global RMSE",
            "e_f": "the last model's global RMSE",
            "e_c": "RMSE upon convergence: e_f + 0.02 (e_0 - e_f)",
            "e_n": "e_c over the range of the surface's truth (NRMSE)",
            "samples_c": "samples at the model whose RMSE is closest to e_c (the earliest on ties)",
            "i_c": "samples_c over the budget",
            "d_c": "distance travelled until then over the grid's side (Euclidean steps)",
            "d_c_sq": "the same with the scripts' squared steps (D4)",
            "e_dc": "e_n d_c",
            "e_dc_sq": "e_n d_c_sq",
            "e_ic": "e_n i_c",
        },
    ),
    "trace_steps": (
        "a view, one row per trace row: the running sums more than one table needs",
        {
            **KEYS,
            "step": COLUMN_DOCS["step"],
            "rmse_unvisited": COLUMN_DOCS["rmse_unvisited"],
            "rmse_true": COLUMN_DOCS["rmse_true"],
            "distance_cum": COLUMN_DOCS["distance_cum"],
            "distance_sq_cum": "sum of squared step lengths up to this step (the scripts', D4)",
        },
    ),
    "surfaces": (
        "one row per surface of the study: its grid, truth and noise",
        {
            "surface": KEYS["surface"],
            "cells": "valid cells of its grid",
            "truth_min": "the smallest value of the noiseless truth",
            "truth_max": "the largest value of the noiseless truth",
            "argmin_x1": "first coordinate of the truth's minimum (km)",
            "argmin_x2": "second coordinate of the truth's minimum (km)",
            "dx": "the grid's spacing (km)",
            "n1": "cells along x1",
            "n2": "cells along x2",
            "units": "the coordinates' unit",
            "field": "what the surface's values are",
            "field_unit": "the values' unit",
            "noise_model": "the observation noise: none, gaussian or uniform (D1)",
            "noise_variance": "the observation noise's variance",
        },
    ),
    "surface_cells": (
        "one row per cell of every surface",
        {
            "surface": KEYS["surface"],
            "cell": COLUMN_DOCS["cell"],
            "x1": "the cell's first coordinate (km)",
            "x2": "the cell's second coordinate (km)",
            "truth": "the noiseless truth there",
            "elevation": "the DEM's elevation there (km; null off the lunar crops)",
        },
    ),
    "final_predictions": (
        "one row per trial and cell: its last model's posterior",
        {
            **KEYS,
            "cell": COLUMN_DOCS["cell"],
            "mean": "the last model's posterior mean there",
            "variance": "the last model's latent posterior variance there",
        },
    ),
    "build": (
        "one row: when and with what the database was built",
        {
            "built_utc": "when the database was built (UTC)",
            "duckdb_version": "the DuckDB version that built it",
        },
    ),
}


def column_doc(table: str, column: str) -> str | None:
    """The description of one column (the implementation key in any table)."""
    if column == "implementation":
        return IMPLEMENTATION
    entry = TABLES.get(table)
    return entry[1].get(column) if entry else None


def column_lines() -> list[str]:
    """Every table and view, then each of its columns (but the trace columns, listed
    once on their own), one line each: the lines of results/README.md's block
    ``database-columns`` and of docs/database.md."""
    lines = []
    for table, (what, columns) in TABLES.items():
        if columns is COLUMN_DOCS:
            lines.append(f"`{table}`: {what}; its columns are the trace columns")
            continue
        lines.append(f"`{table}`: {what}")
        lines += [f"`{table}.{column}`: {doc}" for column, doc in columns.items()]
    lines.append(
        f"`implementation` (in every per-trial table of a combined database): {IMPLEMENTATION}"
    )
    return lines


def describe(con: duckdb.DuckDBPyConnection) -> None:
    """Write each table's, view's and column's description into the open database
    (``COMMENT ON``), so that ``duckdb_tables()``, ``duckdb_views()`` and
    ``duckdb_columns()`` hold them; a column with no description is left without one
    (tests/test_database_columns.py requires every column to have one)."""
    views = {name for (name,) in con.execute(
        "SELECT view_name FROM duckdb_views() WHERE NOT internal"
    ).fetchall()}  # fmt: skip
    columns = con.execute(
        "SELECT table_name, column_name FROM duckdb_columns() WHERE NOT internal "
        "ORDER BY table_name, column_index"
    ).fetchall()

    def quoted(text: str) -> str:
        return "'" + text.replace("'", "''") + "'"

    for table in dict.fromkeys(table for table, _ in columns):
        if table in TABLES:
            kind = "VIEW" if table in views else "TABLE"
            con.execute(f'COMMENT ON {kind} "{table}" IS {quoted(TABLES[table][0])}')
    for table, column in columns:
        doc = column_doc(table, column)
        if doc is not None:
            con.execute(f'COMMENT ON COLUMN "{table}"."{column}" IS {quoted(doc)}')
