"""The reproduction's figures, from the results database only: the surfaces (paper
Fig. 3), each strategy's best trial (its Fig. 8 layout), the learning curves and the
boxplots of convergence.

Each function takes an open read-only DuckDB connection and writes one PNG, with the
conventions of :mod:`gpal.figures.style`.
"""

from __future__ import annotations

from pathlib import Path

import duckdb
import numpy as np
import pandas as pd

from gpal.data.grid import Grid
from gpal.data.surfaces import Surface
from gpal.figures.style import (
    add_note,
    axis_unit,
    curves_by_config,
    field_of,
    label_map_axes,
    legend_beside,
    map_image,
    ordered_configs,
    plt,
    save_figure,
    strategy_colour,
    surface_heading,
)
from gpal.trial.seeding import stream

#: (column, panel title, axis label, unit); None: the unit of the surface's field.
BOX_METRICS = (
    ("samples_to_converge", "samples until convergence", "samples", ""),
    ("distance_to_converge", "distance until convergence", "distance travelled", "km"),
    ("rmse_at_converge", "RMSE upon convergence", "RMSE against the truth", None),
)


def plot_surfaces(con: duckdb.DuckDBPyConnection, out: Path) -> None:
    """Every surface's truth, plus the DEM of the largest lunar crop (paper Fig. 3).

    Each panel is titled with its surface and field; its colour bar gives the field and
    its unit."""
    cells = con.execute("SELECT * FROM surface_cells ORDER BY surface, cell").df()
    fields = con.execute(
        "SELECT surface, field, field_unit, units, noise_model, noise_variance FROM surfaces"
    ).df()
    fields = fields.set_index("surface")
    seed = con.execute("SELECT min(seed), min(base_seed) FROM trials").fetchone()
    panels: list[tuple[str, pd.DataFrame, str, str]] = []
    for name, group in cells.groupby("surface", sort=True):
        facts = fields.loc[name]
        field, unit = facts.field, facts.field_unit
        if facts.noise_model == "none" or not facts.noise_variance:
            panels.append((f"{name}: {field}", group, "truth", f"{field} ({unit})"))
            continue
        group = group.assign(observed=observed_field(group, facts, name, seed[1], seed[0]))
        title = f"{name}: as trial seed {seed[0]} reads it ({facts.noise_model} noise)"
        panels.append((title, group, "observed", f"observed {field} ({unit})"))
    lunar = cells[cells["elevation"].notna()]
    if not lunar.empty:
        largest = lunar.groupby("surface").size().idxmax()
        panels.append(
            (
                f"{largest}: DEM elevation",
                lunar[lunar.surface == largest],
                "elevation",
                "elevation (km)",
            )
        )
    ncols = min(4, len(panels))
    nrows = int(np.ceil(len(panels) / ncols))
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(4.6 * ncols, 3.8 * nrows), squeeze=False, layout="constrained"
    )
    for ax, (title, group, column, bar_label) in zip(axes.flat, panels, strict=False):
        image, extent = map_image(group, column)
        shown = ax.imshow(image, origin="lower", extent=extent, cmap="viridis")
        fig.colorbar(shown, ax=ax, shrink=0.8, label=bar_label)
        ax.set_title(title, fontsize=9)
        label_map_axes(ax, str(fields.loc[group.surface.iloc[0], "units"]))
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    save_figure(fig, out)


def observed_field(
    cells: pd.DataFrame, facts: pd.Series, surface: str, base_seed: int, seed: int
) -> np.ndarray:
    """The noisy field trial ``seed`` of a noisy surface reads, cell by cell: the truth
    plus the draw of its noise stream (:meth:`gpal.data.surfaces.Surface.observed`)."""
    grid = Grid(np.unique(cells.x1), np.unique(cells.x2))
    truth = cells.sort_values("cell").truth.to_numpy()
    field = Surface(surface, grid, truth, facts.noise_model, float(facts.noise_variance))
    return field.observed(stream(base_seed, surface, seed, "noise"))


def plot_boxplots(con: duckdb.DuckDBPyConnection, surface: str, out: Path) -> None:
    """Samples, distance and RMSE until convergence per strategy x horizon.

    Only converged trials have these values, so a configuration that never converged
    is an empty slot, named in the note under the figure; the convergence rate is
    written above each slot and the boxes take their strategy's colour. The runs of a
    configuration whose seeds all gave the same run (a fixed path on a noiseless surface)
    are one point, marked "identical runs" above the slot rather than counted as n.
    """
    metrics = con.execute(
        "SELECT * FROM metrics WHERE surface = ? ORDER BY strategy, horizon, seed", [surface]
    ).df()
    summary = con.execute(
        "SELECT strategy, horizon, trials, distinct_runs, converged_trials, convergence_rate "
        "FROM summary "
        "WHERE surface = ? ORDER BY strategy, horizon",
        [surface],
    ).df()
    field, unit = field_of(con, surface)
    configs = ordered_configs(summary)
    labels = [f"{s} {h}" for s, h in configs]
    fig, axes = plt.subplots(
        1, len(BOX_METRICS), figsize=(5.5 * len(BOX_METRICS), 4.8), gridspec_kw={"wspace": 0.35}
    )  # room for each panel's y label beside its neighbour's tick labels
    for ax, (column, title, axis, metric_unit) in zip(axes, BOX_METRICS, strict=True):
        data = [
            metrics.loc[
                (metrics.strategy == s) & (metrics.horizon == h) & metrics.converged, column
            ]
            .dropna()
            .to_numpy()
            for s, h in configs
        ]
        boxes = ax.boxplot(data, tick_labels=labels, showfliers=True, patch_artist=True)
        for patch, (strategy, _) in zip(boxes["boxes"], configs, strict=True):
            patch.set_facecolor(strategy_colour(strategy))
            patch.set_alpha(0.6)
        rows = [
            summary[(summary.strategy == s) & (summary.horizon == h)].iloc[0] for s, h in configs
        ]
        identical = [row.trials > 1 and row.distinct_runs == 1 for row in rows]
        for k, values in enumerate(data, start=1):  # every run, so one run is visible
            values = values[:1] if identical[k - 1] else values  # identical runs: one point
            ax.plot(np.full(len(values), k), values, ".", color="black", ms=4, zorder=3)
        top = ax.get_ylim()[1]
        for k, row in enumerate(rows, start=1):
            ax.annotate(
                f"{100 * float(row.convergence_rate):.0f}%"
                + (f"\n{row.trials} identical runs" if identical[k - 1] else ""),
                (k, top),
                ha="center",
                va="bottom",
                fontsize=7,
                annotation_clip=False,
            )
        ax.set_title(title, fontsize=10, pad=14)
        ax.set_ylabel(
            axis
            + (
                axis_unit(unit)
                if metric_unit is None
                else axis_unit(metric_unit or "dimensionless")
            )
        )
        if not any(len(d) for d in data):
            ax.set_ylim(0, 1)
            ax.set_yticks([])
            ax.text(0.5, 0.5, "no trial converged", ha="center", transform=ax.transAxes)
        ax.set_xlabel("strategy and horizon (cells)")
        ax.tick_params(axis="x", labelsize=7, labelrotation=55)
        plt.setp(ax.get_xticklabels(), ha="right", rotation_mode="anchor")
    empty = summary[summary.converged_trials == 0]  # in strategy, numeric-horizon order
    add_note(
        fig,
        [
            f"No box for {r.strategy} {r.horizon}: none of its {r.trials} trial(s) converged."
            for r in empty.itertuples()
        ],
    )
    fig.suptitle(
        f"{surface_heading(surface, field)}: converged trials (convergence rate above each slot)",
        fontsize=11,
        y=1.03,
    )
    save_figure(fig, out)


#: The strategy's best trial on a surface: a converged trial first, then the lowest RMSE
#: at convergence (the final RMSE for a trial that never converged), then the smallest
#: horizon and seed.
EXAMPLE_SQL = """
SELECT m.surface, m.strategy, m.horizon, m.seed, m.converged
FROM metrics m
WHERE m.surface = ? AND m.strategy = ?
ORDER BY m.converged DESC, coalesce(m.rmse_at_converge, m.final_rmse), m.horizon, m.seed
LIMIT 1
"""


def example_trial(
    con: duckdb.DuckDBPyConnection, surface: str, strategy: str
) -> tuple[str, int, bool]:
    """The (horizon, seed) of the strategy's best trial on the surface (:data:`EXAMPLE_SQL`),
    and whether it converged (if not, no trial of the strategy there did)."""
    keys = con.execute(EXAMPLE_SQL, [surface, strategy]).fetchone()
    if keys is None:
        raise ValueError(
            f"no trial of {strategy} on {surface} in the database: name a strategy and "
            "surface of the run"
        )
    return str(keys[2]), int(keys[3]), bool(keys[4])


def trial_rows(
    con: duckdb.DuckDBPyConnection, surface: str, strategy: str, horizon: str, seed: int
) -> pd.DataFrame:
    """One trial's trace rows in step order."""
    return con.execute(
        "SELECT * FROM traces WHERE surface = ? AND strategy = ? AND horizon = ? AND seed = ? "
        "ORDER BY step",
        [surface, strategy, horizon, seed],
    ).df()


def plot_example(con: duckdb.DuckDBPyConnection, surface: str, strategy: str, out: Path) -> None:
    """The 2x2 figure of the strategy's best trial on the surface (paper Fig. 8 layout).

    a) path over the truth; b) truth vs final prediction; c) posterior variance vs
    samples; d) global and local RMSE vs samples.
    """
    horizon, seed, converged = example_trial(con, surface, strategy)
    trace = trial_rows(con, surface, strategy, horizon, seed)
    field, unit = field_of(con, surface)
    cells = con.execute(
        "SELECT * FROM surface_cells WHERE surface = ? ORDER BY cell", [surface]
    ).df()
    final = con.execute(
        "SELECT cell, mean FROM final_predictions WHERE surface = ? AND strategy = ? "
        "AND horizon = ? AND seed = ? ORDER BY cell",
        [surface, strategy, horizon, seed],
    ).df()
    fig, axes = plt.subplots(2, 2, figsize=(10.5, 8.4), layout="constrained")
    image, extent = map_image(cells, "truth")
    ax = axes[0, 0]
    shown = ax.imshow(image, origin="lower", extent=extent, cmap="viridis")
    fig.colorbar(shown, ax=ax, shrink=0.85, label=f"truth: {field}{axis_unit(unit)}")
    ax.plot(trace.x1, trace.x2, "-", color="white", lw=0.8)
    ax.plot(trace.x1, trace.x2, ".", color="red", ms=3, label="samples")
    ax.plot(trace.x1.iloc[0], trace.x2.iloc[0], "o", color="orange", ms=6, label="start")
    ax.set_title("a) path over the truth")
    label_map_axes(ax)
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.14), ncol=2, fontsize=7)  # below it
    ax = axes[0, 1]
    merged = cells.merge(final, on="cell")
    if merged.empty:
        ax.text(0.5, 0.5, "no GP model in this trial", ha="center", transform=ax.transAxes)
    else:
        ax.scatter(merged.truth, merged["mean"], s=6, alpha=0.6, color=strategy_colour(strategy))
        lo, hi = np.nanmin(merged.truth), np.nanmax(merged.truth)
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="prediction = truth")
        ax.legend(fontsize=7)
    ax.set_xlabel(f"truth{axis_unit(unit)}")
    ax.set_ylabel(f"final posterior mean{axis_unit(unit)}")
    ax.set_title("b) truth vs prediction (every cell)")
    n = trace.step + 1
    square = "dimensionless" if unit == "dimensionless" else f"({unit})²"
    ax = axes[1, 0]
    ax.plot(n, trace.var_mean, label="global mean")
    ax.plot(n, trace.var_max, label="global max")
    ax.plot(n, trace.var_mean_local, "--", label="local mean")
    ax.set_yscale("log")
    ax.set_xlabel("samples")
    ax.set_ylabel("posterior variance" + ("" if square == "dimensionless" else f" {square}"))
    ax.set_title("c) posterior variance")
    ax.legend(fontsize=7)
    ax = axes[1, 1]
    ax.plot(n, trace.rmse_true, label="global RMSE")
    ax.plot(n, trace.rmse_local, "--", label="local RMSE")  # = global for 'global'

    ax.set_xlabel("samples")
    ax.set_ylabel(f"RMSE against the truth{axis_unit(unit)}")
    ax.set_title("d) RMSE vs samples")
    ax.legend(fontsize=7)
    which = "best trial" if converged else "lowest final RMSE; none of its trials converged"
    fig.suptitle(f"{surface}: {strategy}, horizon {horizon}, seed {seed} ({which})")
    if trace.rmse_true.isna().all():
        add_note(fig, [f"No curves in c) and d): no GP model in the trial's {len(trace)} samples."])
    save_figure(fig, out)


LEARNING_CURVES_SQL = """
SELECT strategy, horizon, step + 1 AS samples,
       median(rmse_true) AS rmse, median(distance_cum) AS distance, count(*) AS trials
FROM traces
WHERE surface = ? AND rmse_true IS NOT NULL
GROUP BY strategy, horizon, step
ORDER BY strategy, horizon, step
"""

NO_MODEL_SQL = """
SELECT strategy, horizon, count(*) AS trials, max(samples_total) AS samples
FROM metrics m
WHERE surface = ? AND NOT EXISTS (
    SELECT 1 FROM traces t
    WHERE t.surface = m.surface AND t.strategy = m.strategy AND t.horizon = m.horizon
      AND t.rmse_true IS NOT NULL
)
GROUP BY strategy, horizon
ORDER BY strategy, horizon
"""


def plot_learning_curves(con: duckdb.DuckDBPyConnection, surface: str, out: Path) -> None:
    """Median global RMSE over seeds vs samples and vs distance, per strategy x horizon.

    Colour is the strategy, line style the horizon (numeric order); a configuration
    without any GP model (a budget no longer than the initial walk) has no curve and is
    named in the note under the figure."""
    curves = con.execute(LEARNING_CURVES_SQL, [surface]).df()
    missing = con.execute(NO_MODEL_SQL, [surface]).df()
    field, unit = field_of(con, surface)
    fig, axes = curves_by_config(
        curves,
        "rmse",
        lambda strategy, horizon: f"{strategy} {horizon}",
        ("samples", "median distance travelled (km)"),
        f"median global RMSE{axis_unit(unit)}",
    )
    legend_beside(fig, axes[1], "strategy, horizon (cells)")
    add_note(
        fig,
        [
            f"No curve for {r.strategy} {r.horizon}: none of its {r.trials} trial(s) "
            f"fitted a GP model ({r.samples} samples, all in the initial walk)."
            for r in missing.itertuples()
        ],
    )
    fig.suptitle(f"{surface_heading(surface, field)}: median learning curves over seeds")
    save_figure(fig, out)
