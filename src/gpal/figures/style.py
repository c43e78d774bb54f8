"""The conventions every figure of gpal shares, and the helpers that keep them.

Figures are drawn from the results database only (never from trace files directly),
and follow the same conventions, so they can be read side by side:

- every axis is labelled with its unit (coordinates and distances in km, the mapped
  field in the unit of the ``surfaces`` table's ``field_unit``), every colour bar too;
- each strategy has one colour in every figure (:func:`strategy_colour`), and horizons
  run in numeric order with ``global`` last (:func:`gpal.strategies.horizons.horizon_key`);
- a configuration of the run that has no curve or no box is named in a note under the
  figure (:func:`add_note`), with the reason (no converged trial, or no GP model in the
  whole trial);
- a figure is saved atomically (:func:`save_figure`).
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from pathlib import Path

import duckdb
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from gpal.files import atomic_path
from gpal.strategies.horizons import horizon_key

#: The built-in strategies' colours (tab10); any other strategy gets one of the rest,
#: chosen from its name, so it is the same in every figure and every run.
STRATEGY_COLOURS = {
    "spiral": "tab:blue",
    "boustrophedon": "tab:orange",
    "gpal": "tab:green",
    "gpal_jump": "tab:red",
    "gpal_norm": "tab:purple",
    "spiral_thinned": "tab:cyan",
    "gpal_disk": "tab:olive",
}
SPARE_COLOURS = ("tab:brown", "tab:pink", "tab:gray")
#: Line styles by horizon rank (numeric order), for the learning curves.
#: One line style per horizon a built-in strategy declares (none shared, so no two curves
#: of one strategy look alike), fixed by the horizon itself, so it is the same in every
#: figure and run; any other horizon gets one of them with a marker, chosen from its text.
HORIZON_STYLES: dict[str, str | tuple] = {
    "1": "-",
    "2": "--",
    "3": ":",
    "4": "-.",
    "5": (0, (5, 1, 1, 1)),
    "7": (0, (1, 3)),
    "10": (0, (3, 1, 1, 1, 1, 1)),
    "global": (0, (8, 3)),
}
SPARE_MARKERS = ("^", "s", "D", "v", "P", "X")


def horizon_style(horizon: str) -> dict[str, object]:
    """The line style (and, for a horizon no built-in strategy declares, marker) of a
    horizon in every figure."""
    if horizon in HORIZON_STYLES:
        return {"linestyle": HORIZON_STYLES[horizon], "marker": None}
    pick = zlib.crc32(horizon.encode())
    styles = list(HORIZON_STYLES.values())
    return {
        "linestyle": styles[pick % len(styles)],
        "marker": SPARE_MARKERS[pick % len(SPARE_MARKERS)],
    }


def strategy_colour(strategy: str) -> str:
    """The strategy's colour in every figure."""
    if strategy in STRATEGY_COLOURS:
        return STRATEGY_COLOURS[strategy]
    return SPARE_COLOURS[zlib.crc32(strategy.encode()) % len(SPARE_COLOURS)]


def map_image(cells: pd.DataFrame, column: str) -> tuple[np.ndarray, list[float]]:
    """A (n2, n1) image of ``column`` for imshow with x1 across and x2 up."""
    x1, x2 = np.unique(cells["x1"]), np.unique(cells["x2"])
    grid = np.full((len(x1), len(x2)), np.nan)
    i1 = np.searchsorted(x1, cells["x1"])
    i2 = np.searchsorted(x2, cells["x2"])
    grid[i1, i2] = cells[column]
    half = (x1[1] - x1[0]) / 2 if len(x1) > 1 else 0.5
    return grid.T, [x1[0] - half, x1[-1] + half, x2[0] - half, x2[-1] + half]


def label_map_axes(ax: plt.Axes, units: str = "km") -> None:
    """Label a map panel's axes with the grid coordinates and their unit."""
    ax.set_xlabel(f"x1 ({units})")
    ax.set_ylabel(f"x2 ({units})")


def save_figure(
    fig: plt.Figure, out: Path, dpi: int = 200, bbox_inches: str | None = "tight"
) -> None:
    """Save ``fig`` atomically (a killed or full-disk save leaves the old figure), then
    close it; ``bbox_inches=None`` keeps the figure's own size."""
    out = Path(out)
    try:
        with atomic_path(out, suffix=f".tmp{out.suffix}") as tmp:
            fig.savefig(tmp, dpi=dpi, bbox_inches=bbox_inches)
    finally:
        plt.close(fig)


def field_of(con: duckdb.DuckDBPyConnection, surface: str) -> tuple[str, str]:
    """The surface's field name and unit (``surfaces.field``, ``surfaces.field_unit``)."""
    row = con.execute("SELECT field, field_unit FROM surfaces WHERE surface = ?", [surface])
    found = row.fetchone()
    return (str(found[0]), str(found[1])) if found else ("field", "field units")


def axis_unit(unit: str) -> str:
    """A unit for an axis label: '' for a dimensionless quantity, else ' (unit)'."""
    return "" if unit == "dimensionless" else f" ({unit})"


def surface_heading(surface: str, field: str) -> str:
    """A figure's heading for a surface: its name, and its field where the name does not
    already say it ("lunar_6km (LAMP on/off ratio)", but "parabola_noisy")."""
    first = field.split()[0].lower() if field.split() else ""
    return surface if first and first in surface.lower() else f"{surface} ({field})"


def add_note(fig: plt.Figure, lines: list[str]) -> None:
    """Write ``lines`` under everything the figure holds: what is missing and why."""
    if not lines:
        return
    renderer = fig.canvas.get_renderer()
    bottom = fig.get_tightbbox(renderer).y0 / fig.get_figheight()  # inches -> fraction
    fig.text(0.01, bottom - 0.02, "\n".join(lines), ha="left", va="top", fontsize=8)


def legend_beside(fig: plt.Figure, ax: plt.Axes, title: str) -> None:
    """``ax``'s legend outside every panel, right of the figure (its layout must be
    constrained): a legend never hides a curve or a path."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(
            handles, labels, loc="outside right upper", fontsize=7, title=title, title_fontsize=7
        )


def ordered_configs(frame: pd.DataFrame) -> list[tuple[str, str]]:
    """The (strategy, horizon) pairs of ``frame``, by strategy, then horizon numerically."""
    pairs = {(str(s), str(h)) for s, h in zip(frame.strategy, frame.horizon, strict=True)}
    return sorted(pairs, key=lambda p: (p[0], horizon_key(p[1])))


def curves_by_config(
    curves: pd.DataFrame,
    y: str,
    label: Callable[[str, str], str],
    xlabels: tuple[str, str],
    ylabel: str,
) -> tuple[plt.Figure, np.ndarray]:
    """Two log-scale panels, ``y`` against samples and against distance, one line per
    strategy x horizon of ``curves``: colour is the strategy, line style the horizon
    (:func:`horizon_style`), and a curve of fewer than 3 points is drawn with markers."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), layout="constrained")
    for strategy, horizon in ordered_configs(curves):
        group = curves[(curves.strategy == strategy) & (curves.horizon == horizon)]
        style = dict(
            color=strategy_colour(strategy),
            **horizon_style(str(horizon)),
            lw=1.3,
            ms=4,
            label=label(strategy, str(horizon)),
        )
        if len(group) < 3:  # a curve of one model is a point
            style["marker"] = style["marker"] or "o"
        axes[0].plot(group.samples, group[y], **style)
        axes[1].plot(group.distance, group[y], **style)
    for ax, xlabel in zip(axes, xlabels, strict=True):
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
    return fig, axes
