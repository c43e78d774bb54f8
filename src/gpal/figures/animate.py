"""Animated trials: the rover's path, the posterior and the RMSE, one frame per sample.

A trace stores the final posterior map only, so the maps in between are recomputed, and
cheaply: no model is refitted. Each trace row records the hyperparameters the trial's
model had at that sample (constant, output scale, two lengthscales, noise), and for fixed
hyperparameters the GP posterior is exact linear algebra. :func:`replay` feeds the
recorded samples into a :class:`gpal.gp.posterior.GridPosterior` with those hyperparameters:
between refits (fast mode) each frame appends its new samples in O(n N); where the
hyperparameters change (every sample in paper mode) it refactorises on the n samples
once, O(n^3 + n^2 N) - never the 100 Adam iterations per fit that the trial paid for. The
replayed RMSE equals the trace's ``rmse_true`` to rounding (tests check this).

A trial longer than ``max_frames`` samples is subsampled: frames at evenly spaced
samples, the first and the last included, so a GIF stays small and a render quick. The
colour scales are fixed over the whole animation: the mean uses the truth's range, the
variance runs from 0 to the largest variance of any frame.
"""

from __future__ import annotations

import base64
import html
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import duckdb
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import torch
from matplotlib.animation import PillowWriter

from gpal.figures.plots import example_trial, trial_rows
from gpal.figures.style import axis_unit, field_of, label_map_axes, map_image, strategy_colour
from gpal.files import atomic_path, write_text
from gpal.gp.model import DTYPE, new_model
from gpal.gp.posterior import GridPosterior

HYPERPARAMETERS = ("constant", "outputscale", "lengthscale1", "lengthscale2", "noise")
MAX_FRAMES = 120
FPS = 8
DPI = 80


@dataclass(frozen=True)
class Frame:
    """The state after sample ``step`` (0-based): posterior mean and variance per cell,
    or None before the first model (the initial walk)."""

    step: int
    mean: np.ndarray | None
    variance: np.ndarray | None


def frame_steps(samples: int, max_frames: int = MAX_FRAMES) -> list[int]:
    """Steps that get a frame: every one, or ``max_frames`` evenly spaced (first and last
    included) when the trial is longer."""
    if samples <= max_frames:
        return list(range(samples))
    return sorted({round(float(s)) for s in np.linspace(0, samples - 1, max_frames)})


def _model_with(values: tuple[float, ...]):  # -> ExactGPModel
    """A GP model holding the recorded hyperparameters (natural units)."""
    constant, outputscale, length1, length2, noise = values
    model = new_model(torch.zeros(1, 2, dtype=DTYPE), torch.zeros(1, dtype=DTYPE))
    model.mean_module.constant = torch.tensor(constant, dtype=DTYPE)
    model.covar_module.outputscale = torch.tensor(outputscale, dtype=DTYPE)
    model.covar_module.base_kernel.lengthscale = torch.tensor([[length1, length2]], dtype=DTYPE)
    model.likelihood.noise = torch.tensor([noise], dtype=DTYPE)
    return model.eval()


def replay(trace: pd.DataFrame, coords: np.ndarray, steps: list[int]) -> list[Frame]:
    """The posterior after each of ``steps``, from the trace's samples and recorded
    hyperparameters (no refit; see the module docstring)."""
    grid_x = torch.tensor(np.array(coords, dtype=np.float64), dtype=DTYPE)
    cells = trace.cell.to_numpy(dtype=int)
    y = trace.y_obs.to_numpy(dtype=float)
    posterior: GridPosterior | None = None
    current: tuple[float, ...] | None = None
    frames = []
    for step in steps:
        row = trace.iloc[step]
        if pd.isna(row.constant):
            frames.append(Frame(step, None, None))
            continue
        values = tuple(float(row[name]) for name in HYPERPARAMETERS)
        n = step + 1
        if posterior is None or values != current or posterior.n > n:
            model = _model_with(values)
            if posterior is None:
                posterior = GridPosterior(model, grid_x, len(trace))
            else:
                posterior.set_model(model)
            posterior.reset([int(c) for c in cells[:n]], y[:n])
            current = values
        else:
            for k in range(posterior.n, n):
                posterior.add(int(cells[k]), float(y[k]), y[: k + 1])
        frames.append(Frame(step, posterior.mean.copy(), posterior.variance.copy()))
    return frames


def animate_trial(
    con: duckdb.DuckDBPyConnection,
    surface: str,
    strategy: str,
    out: Path,
    horizon: str | None = None,
    seed: int | None = None,
    max_frames: int = MAX_FRAMES,
    fps: int = FPS,
    progress: Callable[[str], None] | None = None,
) -> tuple[str, int, int]:
    """Render one trial (by default the strategy's best one) as a GIF at ``out``; return
    (horizon, seed, frames)."""
    if horizon is None or seed is None:
        horizon, seed, _ = example_trial(con, surface, strategy)
    trace = trial_rows(con, surface, strategy, horizon, seed)
    if trace.empty:
        raise ValueError(
            f"no trial {strategy} horizon {horizon} seed {seed} on {surface} in the database: "
            "name one of the run's trials"
        )
    cells = con.execute(
        "SELECT cell, x1, x2, truth FROM surface_cells WHERE surface = ? ORDER BY cell", [surface]
    ).df()
    field, unit = field_of(con, surface)
    steps = frame_steps(len(trace), max_frames)
    frames = replay(trace, cells[["x1", "x2"]].to_numpy(), steps)
    figure = _draw(trace, cells, frames, (surface, strategy, horizon, seed), (field, unit))
    label = f"{surface}/{strategy}/h={horizon}/seed={seed}"
    next_decile = [1]

    def said(done: int, total: int) -> None:
        while progress and (done + 1) * 10 >= next_decile[0] * total and next_decile[0] <= 10:
            progress(f"{label}: frame {done + 1}/{total} ({next_decile[0] * 10}%)")
            next_decile[0] += 1

    fig, update = figure
    writer = PillowWriter(fps=fps)
    try:
        with atomic_path(Path(out), suffix=".tmp.gif") as tmp:
            saving = writer.saving(fig, str(tmp), dpi=DPI)  # PillowWriter writes on exit
            with saving:
                for k in range(len(frames)):
                    update(k)
                    writer.grab_frame()  # one draw per frame
                    said(k, len(frames))
    finally:
        plt.close(fig)
    return horizon, seed, len(frames)


def _draw(trace, cells, frames, keys, field_unit):
    """The figure and its per-frame update function: a) truth and path, b) posterior
    mean, c) posterior variance (fixed colour scales), d) RMSE against the samples."""
    surface, strategy, horizon, seed = keys
    field, unit = field_unit
    truth, extent = map_image(cells, "truth")
    lo, hi = float(np.nanmin(cells.truth)), float(np.nanmax(cells.truth))
    var_max = max([float(np.nanmax(f.variance)) for f in frames if f.variance is not None] or [1])
    fig, axes = plt.subplots(2, 2, figsize=(9.5, 8), layout="constrained")
    images = {}
    titles = {"truth": "a) path over the truth", "mean": "b) posterior mean",
              "variance": "c) posterior variance"}  # fmt: skip
    bars = {
        "truth": f"truth: {field}{axis_unit(unit)}",
        "mean": f"posterior mean{axis_unit(unit)}",
        "variance": "posterior variance" + ("" if unit == "dimensionless" else f" ({unit})²"),
    }
    for ax, key, limits, cmap in (
        (axes[0, 0], "truth", (lo, hi), "viridis"),
        (axes[0, 1], "mean", (lo, hi), "viridis"),
        (axes[1, 0], "variance", (0.0, var_max), "magma"),
    ):
        start = truth if key == "truth" else np.full_like(truth, np.nan)
        images[key] = ax.imshow(
            start, origin="lower", extent=extent, cmap=cmap, vmin=limits[0], vmax=limits[1]
        )
        fig.colorbar(images[key], ax=ax, shrink=0.85, label=bars[key])
        ax.set_title(titles[key], fontsize=10)
        label_map_axes(ax)
    paths = [ax.plot([], [], "-", color="white", lw=0.8)[0] for ax in axes.flat[:3]]
    dots = [ax.plot([], [], "o", color="red", ms=3)[0] for ax in axes.flat[:3]]
    ax = axes[1, 1]
    n = trace.step.to_numpy() + 1
    rmse = trace.rmse_true.to_numpy(dtype=float)
    (curve,) = ax.plot([], [], color=strategy_colour(strategy), lw=1.3)
    ax.set_xlim(1, len(trace))
    finite = rmse[np.isfinite(rmse)]
    if finite.size:
        ax.set_yscale("log")
        ax.set_ylim(finite.min() * 0.8, finite.max() * 1.25)
    ax.set_xlabel("samples")
    ax.set_ylabel(f"global RMSE against the truth{axis_unit(unit)}")
    ax.set_title("d) RMSE vs samples", fontsize=10)
    status = fig.suptitle("")
    empty = np.full_like(truth, np.nan)
    mask = cells[["x1", "x2"]].assign(v=0.0)

    def update(k: int) -> list:
        frame = frames[k]
        upto = trace.iloc[: frame.step + 1]
        for path, dot in zip(paths, dots, strict=True):
            path.set_data(upto.x1, upto.x2)
            dot.set_data(upto.x1.iloc[-1:], upto.x2.iloc[-1:])
        for key, values in (("mean", frame.mean), ("variance", frame.variance)):
            images[key].set_data(
                empty if values is None else map_image(mask.assign(v=values), "v")[0]
            )
        curve.set_data(n[: frame.step + 1], rmse[: frame.step + 1])
        phase = " (initial walk: no model yet)" if frame.mean is None else ""
        status.set_text(
            f"{surface}: {strategy}, horizon {horizon}, seed {seed}: "
            f"sample {frame.step + 1} of {len(trace)}{phase}"
        )
        return [*paths, *dots, curve, status, *images.values()]

    update(len(frames) - 1)  # lay the figure out once, at its fullest, then keep it fixed
    fig.canvas.draw()
    fig.set_layout_engine("none")
    return fig, update


def write_page(gif: Path, out: Path, title: str, note: str) -> None:
    """An HTML page showing ``gif`` (embedded), for reports that show HTML but not GIFs."""
    data = base64.b64encode(Path(gif).read_bytes()).decode()
    write_text(
        out,
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<title>{html.escape(title)}</title></head><body style="font-family:sans-serif">'
        f"<h1>{html.escape(title)}</h1><p>{html.escape(note)}</p>"
        f'<img alt="{html.escape(title)}" src="data:image/gif;base64,{data}"></body></html>\n',
    )


def stderr_line(text: str) -> None:
    print(text, file=sys.stderr, flush=True)
