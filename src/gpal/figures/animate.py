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
pictures and their colour scales: :mod:`gpal.figures.frames`.
"""

from __future__ import annotations

import base64
import html
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import torch

from gpal.figures.frames import Trial, draw_frames, write_gif
from gpal.figures.plots import example_trial, trial_rows
from gpal.figures.style import field_of
from gpal.files import write_text
from gpal.gp.model import DTYPE, new_model, raw_vector
from gpal.gp.posterior import GridPosterior

HYPERPARAMETERS = ("constant", "outputscale", "lengthscale1", "lengthscale2", "noise")
MAX_FRAMES = 120
FPS = 8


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
    hyperparameters (no refit; see the module docstring), on one torch thread: a render
    runs as one job beside others, as a trial does (`gpal trial`)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _replay(trace, coords, steps)
    finally:
        torch.set_num_threads(threads)


def _replay(trace: pd.DataFrame, coords: np.ndarray, steps: list[int]) -> list[Frame]:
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
            raw = raw_vector(_model_with(values))
            if posterior is None:
                posterior = GridPosterior(raw, grid_x, len(trace))
            else:
                posterior.set_raw(raw)
            posterior.reset([int(c) for c in cells[:n]], y[:n])
            current = values
        else:
            for k in range(posterior.n, n):
                posterior.add(int(cells[k]), float(y[k]), y[: k + 1])
        frames.append(Frame(step, posterior.mean.copy(), posterior.variance.copy()))
    return frames


def load_trial(
    con: duckdb.DuckDBPyConnection,
    surface: str,
    strategy: str,
    horizon: str | None = None,
    seed: int | None = None,
) -> Trial:
    """The trial ``horizon``/``seed`` of ``strategy`` on ``surface`` (by default the
    strategy's best one) from the database, with its surface's cells and labels."""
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
    return Trial(trace, cells, surface, strategy, str(horizon), int(seed), field, unit)


@dataclass(frozen=True)
class Rendered:
    """What :func:`animate_trial` rendered, and the CPU seconds (this process, every
    thread) of each of its phases: ``replay``, ``draw``, ``encode``."""

    horizon: str
    seed: int
    frames: int
    cpu_seconds: dict[str, float]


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
) -> Rendered:
    """Render one trial (by default the strategy's best one) as a GIF at ``out``."""
    trial = load_trial(con, surface, strategy, horizon, seed)
    label = f"{surface}/{strategy}/h={trial.horizon}/seed={trial.seed}"
    next_decile = [1]

    def said(done: int, total: int) -> None:
        while progress and (done + 1) * 10 >= next_decile[0] * total and next_decile[0] <= 10:
            progress(f"{label}: frame {done + 1}/{total} ({next_decile[0] * 10}%)")
            next_decile[0] += 1

    seconds: dict[str, float] = {}
    clock = time.process_time()
    steps = frame_steps(len(trial.trace), max_frames)
    frames = replay(trial.trace, trial.cells[["x1", "x2"]].to_numpy(), steps)
    seconds["replay"], clock = time.process_time() - clock, time.process_time()
    pictures = draw_frames(trial, frames, said)
    seconds["draw"], clock = time.process_time() - clock, time.process_time()
    write_gif(pictures, out, fps)
    seconds["encode"] = time.process_time() - clock
    return Rendered(trial.horizon, trial.seed, len(frames), seconds)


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
