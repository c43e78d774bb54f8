"""The figures of the fit-mode benchmarks: the cells of the fast-vs-paper rule and the
shadow fits (``gpal bench compare-fit-modes``), and the time per step of a fast trial
(``gpal bench speed``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from gpal.figures.style import save_figure
from gpal.validation.rule import METRICS, Cell
from gpal.validation.shadow import TOLERANCE

#: Differences below this (percent) are drawn at it, so that a log axis can show them.
FLOOR_PERCENT = 0.01


def plot_cells(cells: Sequence[Cell], out: Path) -> None:
    """Each counted cell's shift in units of its margin d, one panel per metric.

    Inside ±1 a difference is below the margin; a flag is outside it; outside ±2 with a
    small p is a large, significant shift (part 2 of the rule)."""
    counted = [c for c in cells if c.counted]
    fig, axes = plt.subplots(
        1, len(METRICS), figsize=(3.2 * len(METRICS), 3.8), sharey=True, layout="constrained"
    )
    labels = sorted({f"{c.surface} h={c.horizon}" for c in cells})
    for ax, (metric, title) in zip(axes, METRICS.items(), strict=True):
        for cell in (c for c in counted if c.metric == metric):
            y = labels.index(f"{cell.surface} h={cell.horizon}")
            colour = "tab:red" if cell.flagged else "tab:blue"
            ax.plot(cell.shift / cell.margin, y, "o", color=colour)
        for bound, style in ((1, "--"), (2, ":")):
            for sign in (-1, 1):
                ax.axvline(sign * bound, color="grey", linestyle=style, linewidth=0.8)
        ax.axvline(0, color="black", linewidth=0.6)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("shift / margin d (fast - paper)")
        ax.set_xlim(-3, 3)
    axes[0].set_yticks(range(len(labels)), labels, fontsize=8)
    axes[0].set_ylabel("surface, horizon (cells)")
    fig.suptitle("Paired shift per cell (red: flagged, |shift| > d; n/a cells not drawn)")
    save_figure(fig, out)


def plot_shadow(points: pd.DataFrame, out: Path) -> None:
    """Relative true-RMSE difference of the fast model from the paper fit on the same data,
    against the sample count, one line per shadow trial."""
    fig, ax = plt.subplots(figsize=(9, 4.5), layout="constrained")
    ax.set_prop_cycle(color=plt.cm.tab20.colors)  # up to 20 trials, each its own colour
    if points.empty:
        ax.text(0.5, 0.5, "no shadow fits in this run", ha="center", transform=ax.transAxes)
        points = pd.DataFrame(columns=["surface", "horizon", "seed", "n", "relative_difference"])
    for (surface, horizon, seed), group in points.groupby(["surface", "horizon", "seed"]):
        percent = np.maximum(group["relative_difference"] * 100, FLOOR_PERCENT)
        ax.plot(group["n"], percent, marker=".", label=f"{surface} h={horizon} s{seed}")
    ax.axhline(TOLERANCE * 100, color="black", linestyle="--", linewidth=0.8,
               label=f"tolerance {TOLERANCE:.0%}")  # fmt: skip
    ax.set_yscale("log")
    ax.set_ylim(FLOOR_PERCENT / 2, 200)
    ax.set_xlabel("samples in the model, n")
    ax.set_ylabel(f"|RMSE fast - RMSE paper| / RMSE paper (%, floor {FLOOR_PERCENT:g})")
    ax.set_title("Townsend: fast model against a paper fit on the same data")
    if not points.empty:
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    save_figure(fig, out)


def plot_step_times(trace: pd.DataFrame, path: Path) -> None:
    """Step time against samples (refits marked) and the cumulative trial time."""
    frame = trace.sort_values("step")
    samples = frame["step"].to_numpy() + 1
    seconds = frame["step_seconds"].to_numpy()
    refit = frame["refit"].fillna(False).astype(bool).to_numpy()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.semilogy(samples[~refit], seconds[~refit] * 1e3, ".", ms=2, label="exact append")
    ax.semilogy(samples[refit], seconds[refit] * 1e3, "o", ms=4, color="C3", label="refit")
    ax.set_xlabel("samples")
    ax.set_ylabel("step time (ms)")
    twin = ax.twinx()
    twin.plot(samples, np.cumsum(seconds), color="k", lw=1, label="cumulative (s)")
    twin.set_ylabel("cumulative trial time (s)")
    lines = ax.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc="upper left", fontsize=8)
    ax.set_title(f"{frame['surface'].iloc[0]} gpal h={frame['horizon'].iloc[0]}: fast mode")
    fig.tight_layout()
    save_figure(fig, path, dpi=120, bbox_inches=None)
