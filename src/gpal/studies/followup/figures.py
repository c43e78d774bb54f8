"""The follow-up study's figure: mean NRMSE against mean samples and mean distance per
policy (its Figs. 6-7), from the results database, with the conventions of
:mod:`gpal.figures.style`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import duckdb

from gpal.figures.style import curves_by_config, legend_beside, save_figure

MEAN_CURVES_SQL = """
SELECT t.strategy, t.horizon, t.step + 1 AS samples,
       avg(t.rmse_true) / (f.truth_max - f.truth_min) AS nrmse,
       avg(t.distance_cum) AS distance, count(*) AS trials
FROM traces t JOIN surfaces f USING (surface)
WHERE t.surface = ? AND t.rmse_true IS NOT NULL
GROUP BY t.strategy, t.horizon, t.step, f.truth_max, f.truth_min
ORDER BY t.strategy, t.horizon, t.step
"""


def plot_mean_nrmse_curves(
    con: duckdb.DuckDBPyConnection,
    surface: str,
    out: Path,
    label: Callable[[tuple[str, str]], str],
) -> None:
    """Mean NRMSE (global RMSE over the truth's range) over seeds against mean samples
    and against mean distance travelled, one line per strategy x horizon named by
    ``label`` (the follow-up's Figs. 6-7). Colour is the strategy, line style the horizon."""
    curves = con.execute(MEAN_CURVES_SQL, [surface]).df()
    units = con.execute("SELECT units FROM surfaces WHERE surface = ?", [surface]).fetchone()
    unit = units[0] if units else "km"
    fig, axes = curves_by_config(
        curves,
        "nrmse",
        lambda strategy, horizon: label((strategy, horizon)),
        ("samples", f"mean distance travelled ({unit})"),
        "mean NRMSE (RMSE / truth range)",
    )
    legend_beside(fig, axes[1], "policy")
    fig.suptitle(f"{surface}: mean NRMSE over seeds")
    save_figure(fig, out)
