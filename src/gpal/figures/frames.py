"""The pictures of an animated trial: a figure drawn once, then per frame only what changes.

The figure has four panels: a) the rover's path over the truth, b) the posterior mean,
c) the posterior variance, d) the global RMSE against the samples. Everything that stays
the same from frame to frame (axes, ticks, labels, the truth, the mean's colour bar) is
drawn once into a background; each frame restores that background and draws only its
changing artists onto it (matplotlib's blitting: ``copy_from_bbox``,
``restore_region``, ``draw_artist``), so a frame costs a few artists, not a whole figure.

Colour scales:

- the mean uses the truth's range in every frame, so it can be compared with panel a and
  with other frames;
- the variance is on a log scale from *the frame's own* smallest to its largest variance
  (rounded outwards to :data:`SCALE_STEPS` times a power of ten), its colour bar redrawn
  for that scale. Within one frame the variance spans decades: near the samples it is
  about the noise over their number, in the gaps it approaches the prior's. A linear
  scale paints everything sampled in the darkest colour; a log scale shows where the
  model is surer or less sure in both. One scale for the whole animation would be set
  by the first models, whose variance is near the prior's everywhere, and squeezes the
  end of the trial into the darkest colours. What the planner acts on, and what a reader
  looks for, is where the model is uncertain *now* relative to the rest of the map; the
  colour bar's numbers (in the field's unit squared) give the level. The rounding also
  means that an animation has a few scales, not one per frame: each scale's colour bar
  is drawn once and its pixels reused.

Before the first model (the initial walk) there is no posterior: panels b and c say so,
and panel b shows the samples so far coloured by their observed values on the mean's
scale.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.artist import Artist
from matplotlib.colors import LogNorm, Normalize
from PIL import Image

from gpal.figures.style import axis_unit, label_map_axes, map_image, strategy_colour
from gpal.files import atomic_path

if TYPE_CHECKING:
    from gpal.figures.animate import Frame

#: Figure size (inches) and resolution of the GIF's frames.
FIGSIZE = (9.5, 8.0)
DPI = 80
#: Background of the mean and variance panels where there is no posterior (yet).
NO_MODEL_COLOUR = "0.45"
#: Pixels kept around the variance colour bar's box when its pixels are reused, for tick
#: labels a little wider at another scale.
BAR_PADDING = 12
WALK_TEXT = "initial walk: no model yet"
#: How many pictures, evenly spaced, the GIF's one palette is made from.
PALETTE_FRAMES = 6
#: A frame's variance scale runs between two of these times a power of ten.
SCALE_STEPS = (1.0, 2.0, 5.0, 10.0)
#: The variance scale spans at most this ratio (a variance rounded to 0 is not -inf).
MAX_SCALE_RATIO = 1e6


@dataclass(frozen=True)
class Trial:
    """One trial as the animation shows it: its trace rows in step order, its surface's
    cells (``cell``, ``x1``, ``x2``, ``truth``, in cell order) and its labels."""

    trace: pd.DataFrame
    cells: pd.DataFrame
    surface: str
    strategy: str
    horizon: str
    seed: int
    field: str
    unit: str


def _step(value: float, up: bool) -> float:
    """``value`` (> 0) rounded up or down to a :data:`SCALE_STEPS` step of its decade."""
    decade = 10.0 ** np.floor(np.log10(value))
    steps = [s * decade for s in SCALE_STEPS]
    if up:
        return float(next(s for s in steps if s >= value * (1 - 1e-12)))
    return float(max(s for s in steps if s <= value * (1 + 1e-12)))


def variance_scale(variance: np.ndarray) -> tuple[float, float]:
    """A frame's log variance scale: its smallest and largest variance, rounded outwards
    to :data:`SCALE_STEPS`, at most :data:`MAX_SCALE_RATIO` apart, never empty."""
    largest = float(np.max(variance))
    top = _step(largest if largest > 0 else 1.0, up=True)
    bottom = _step(max(float(np.min(variance)), top / MAX_SCALE_RATIO), up=False)
    return (bottom if bottom < top else _step(top * 0.99, up=False)), top


def variance_label(unit: str) -> str:
    """The variance colour bar's label: the quantity and its unit (the field's, squared)."""
    squared = "dimensionless" if unit == "dimensionless" else f"({unit})²"
    return f"posterior variance ({squared})"


class _Artists:
    """The figure and its changing artists, and how to move them to a frame."""

    def __init__(self, trial: Trial, frames: Sequence[Frame]) -> None:
        self.trial, self.frames = trial, frames
        cells, trace = trial.cells, trial.trace
        truth, extent = map_image(cells, "truth")
        index, _ = map_image(cells.assign(k=np.arange(len(cells))), "k")
        self.placed = np.isfinite(index)  # image pixels that hold a cell
        self.index = index[self.placed].astype(int)
        self.empty = np.full_like(truth, np.nan)
        lo, hi = float(np.nanmin(cells.truth)), float(np.nanmax(cells.truth))
        self.fig, axes = plt.subplots(2, 2, figsize=FIGSIZE, dpi=DPI, layout="constrained")
        maps = {"truth": axes[0, 0], "mean": axes[0, 1], "variance": axes[1, 0]}
        unit = trial.unit
        self.images = {}
        self.bars = {}
        for key, title, label, cmap, limits in (
            ("truth", "a) path over the truth", f"truth: {trial.field}{axis_unit(unit)}",
             "viridis", (lo, hi)),
            ("mean", "b) posterior mean", f"posterior mean{axis_unit(unit)}", "viridis", (lo, hi)),
            ("variance", "c) posterior variance (log scale: this frame's range)",
             variance_label(unit), "magma", None),
        ):  # fmt: skip
            ax = maps[key]
            start = truth if key == "truth" else self.empty
            norm = LogNorm(1.0, 10.0) if limits is None else Normalize(*limits)
            self.images[key] = ax.imshow(start, origin="lower", extent=extent, cmap=cmap, norm=norm)
            self.bars[key] = self.fig.colorbar(self.images[key], ax=ax, shrink=0.85, label=label)
            ax.set_title(title, fontsize=10)
            label_map_axes(ax)
        self.paths = {k: ax.plot([], [], "-", color="white", lw=0.8)[0] for k, ax in maps.items()}
        self.dots = {k: ax.plot([], [], "o", color="red", ms=3)[0] for k, ax in maps.items()}
        self.observed = maps["mean"].scatter(
            [], [], c=[], s=30, cmap="viridis", vmin=lo, vmax=hi, edgecolors="white",
            linewidths=0.5, zorder=3,
        )  # fmt: skip
        self.walk_texts = [
            ax.text(
                0.5, 0.06, text, transform=ax.transAxes, ha="center", va="bottom",
                fontsize=9, bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85},
            )
            for ax, text in (
                (maps["mean"], f"{WALK_TEXT}\n(dots: the samples' observed values)"),
                (maps["variance"], WALK_TEXT),
                (axes[1, 1], f"{WALK_TEXT}:\nthe RMSE starts with the first model"),
            )
        ]  # fmt: skip
        for key in ("mean", "variance"):
            maps[key].set_facecolor(NO_MODEL_COLOUR)
        self.maps = maps
        # The shown frame's variance scale (None: no model).
        self.scale: tuple[float, float] | None = None
        ax = axes[1, 1]
        self.n = trace.step.to_numpy() + 1
        self.rmse = trace.rmse_true.to_numpy(dtype=float)
        (self.curve,) = ax.plot([], [], color=strategy_colour(trial.strategy), lw=1.3)
        ax.set_xlim(1, len(trace))
        finite = self.rmse[np.isfinite(self.rmse)]
        if finite.size:
            ax.set_yscale("log")
            ax.set_ylim(finite.min() * 0.8, finite.max() * 1.25)
        ax.set_xlabel("samples")
        ax.set_ylabel(f"global RMSE against the truth{axis_unit(unit)}")
        ax.set_title("d) RMSE vs samples", fontsize=10)
        self.fig.suptitle(
            f"{trial.surface}: {trial.strategy}, horizon {trial.horizon}, seed {trial.seed}"
        )
        # Only the sample count changes: a short text is quick to redraw.
        self.status = self.fig.text(0.99, 0.995, "", ha="right", va="top", fontsize=10)
        self.x1 = trace.x1.to_numpy(dtype=float)
        self.x2 = trace.x2.to_numpy(dtype=float)
        self.y = trace.y_obs.to_numpy(dtype=float)

    def changing(self) -> list[Artist]:
        """The artists a frame redraws, in drawing order (the spines of the mean and
        variance panels over their images, the path over everything), but for the
        variance colour bar (see :func:`draw_frames`)."""
        out: list[Artist] = []
        for key, ax in self.maps.items():
            if key != "truth":
                out += [self.images[key], *ax.spines.values()]
            if key == "mean":
                out.append(self.observed)
            out += [self.paths[key], self.dots[key]]
        return [*out, self.curve, *self.walk_texts, self.status]

    def _image(self, values: np.ndarray | None) -> np.ndarray:
        if values is None:
            return self.empty
        image = self.empty.copy()
        image[self.placed] = values[self.index]
        return image

    def show(self, k: int) -> None:
        """Move every changing artist to frame ``k``."""
        frame = self.frames[k]
        upto = frame.step + 1
        for key in self.maps:
            self.paths[key].set_data(self.x1[:upto], self.x2[:upto])
            self.dots[key].set_data(self.x1[upto - 1 : upto], self.x2[upto - 1 : upto])
        walking = frame.mean is None
        self.images["mean"].set_data(self._image(frame.mean))
        variance = frame.variance
        self.scale = None
        if variance is not None:
            self.scale = variance_scale(variance)
            variance = np.maximum(variance, self.scale[0])  # no 0 on a log scale
            self.images["variance"].set_clim(*self.scale)
        self.images["variance"].set_data(self._image(variance))
        for text in self.walk_texts:
            text.set_visible(walking)
        self.observed.set_visible(walking)
        if walking:
            self.observed.set_offsets(np.column_stack([self.x1[:upto], self.x2[:upto]]))
            self.observed.set_array(self.y[:upto])
        self.curve.set_data(self.n[:upto], self.rmse[:upto])
        self.status.set_text(f"sample {upto} of {len(self.trial.trace)}")


def draw_frames(
    trial: Trial, frames: Sequence[Frame], progress: Callable[[int, int], None] | None = None
) -> list[Image.Image]:
    """One RGB picture per frame; ``progress(k, total)`` after frame ``k`` (0-based).

    The layout is fixed once, at the last frame (the fullest: the whole path, the whole
    RMSE curve), so that nothing moves between frames. The variance colour bar is drawn
    once per scale (the first frame with that scale) and its pixels restored in later
    frames with the same scale.
    """
    artists = _Artists(trial, frames)
    fig = artists.fig
    try:
        canvas = fig.canvas
        artists.show(len(frames) - 1)
        bar = artists.bars["variance"].ax
        changing = artists.changing()
        for artist in [*changing, bar]:
            artist.set_animated(True)  # left out of the background, not out of the layout
        canvas.draw()
        fig.set_layout_engine("none")
        background = canvas.copy_from_bbox(fig.bbox)
        bar_box = bar.get_tightbbox(canvas.get_renderer()).padded(BAR_PADDING)
        bars = {}
        pictures = []
        for k in range(len(frames)):
            artists.show(k)
            canvas.restore_region(background)
            if artists.scale in bars:
                canvas.restore_region(bars[artists.scale])
            elif artists.scale is not None:
                fig.draw_artist(bar)
                bars[artists.scale] = canvas.copy_from_bbox(bar_box)
            for artist in changing:
                fig.draw_artist(artist)
            rgba = np.asarray(canvas.buffer_rgba())
            pictures.append(Image.fromarray(rgba[..., :3]))  # a copy: the buffer is reused
            if progress:
                progress(k, len(frames))
    finally:
        plt.close(fig)
    return pictures


def write_gif(pictures: Sequence[Image.Image], out: Path, fps: int) -> None:
    """Write ``pictures`` as a looping GIF at ``fps`` frames per second, atomically.

    Every frame is mapped, undithered, onto one 256-colour palette made from
    :data:`PALETTE_FRAMES` evenly spaced pictures together (the first and the last
    included): between them they hold the colours the figure uses (the no-model
    background and notes, both colour maps as far as the maps reach), and flat plot
    colours need no dithering. One palette makes the GIF smaller and its encoding
    quicker than a palette of its own for each frame.
    """
    picks = np.unique(np.linspace(0, len(pictures) - 1, PALETTE_FRAMES).round().astype(int))
    sample = Image.new("RGB", (pictures[0].width, pictures[0].height * len(picks)))
    for row, k in enumerate(picks):
        sample.paste(pictures[k], (0, row * pictures[0].height))
    palette = sample.quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    frames = [p.quantize(palette=palette, dither=Image.Dither.NONE) for p in pictures]
    with atomic_path(Path(out), suffix=".tmp.gif") as tmp:
        frames[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=frames[1:],
            duration=round(1000 / fps),
            loop=0,
        )
