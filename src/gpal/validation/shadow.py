"""Shadow paper fits: how far is a fast trial's model from the paper fit on the same data?

Where a paper-mode trial is too expensive to run (Townsend: up to 1301 samples, a
fresh 100-iteration fit at each), a fast trial is run and, at every ``every``-th sample
count past the dense-refit phase, the paper fit (a fresh model, GPyTorch's Adam from
the defaults; :class:`gpal.gp.learner.Learner` in ``paper`` mode) is also made on exactly the
trial's data. The shadow never steers: the trial goes on with its fast model. Each
shadow point records both models' true RMSE over the grid, their hyperparameters and
the next cell each would choose.

Rule (part 4 of docs/fit_modes.md): |RMSE_fast - RMSE_paper| / RMSE_paper <= 0.10 at
no fewer than 90 % of the points; next-cell agreement is information.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, replace

import numpy as np
import pandas as pd

from gpal.data.surfaces import Surface
from gpal.gp.learner import Learner
from gpal.gp.posterior import GridPosterior
from gpal.gp.schedule import FitSettings
from gpal.trial.simulate import ModelStep

#: Relative RMSE difference a shadow point may have, and the share of points that must.
TOLERANCE = 0.10
SHARE = 0.90
HYPERPARAMETERS = ("constant", "noise", "outputscale", "lengthscale1", "lengthscale2")


def due(n: int, settings: FitSettings, every: int) -> bool:
    """A shadow point: every ``every``-th sample count past the dense-refit phase."""
    return n > settings.dense_until and n % every == 0


class ShadowFits:
    """A trial observer that makes the paper fit beside the fast model at the due steps."""

    def __init__(self, surface: Surface, settings: FitSettings, every: int, progress=None) -> None:
        self.surface = surface
        self.settings = settings
        self.every = every
        self.paper = replace(settings, mode="paper")
        self.valid = np.isfinite(surface.truth)
        self.rows: list[dict[str, object]] = []
        self.progress = progress

    def _rmse(self, posterior: GridPosterior) -> float:
        error = posterior.mean[self.valid] - self.surface.truth[self.valid]
        return float(np.sqrt(np.mean(error**2)))

    def __call__(self, step: ModelStep) -> None:
        if not due(step.n, self.settings, self.every):
            return
        learner = Learner(self.surface.grid.coords, step.n, self.paper)
        record = learner.update(list(step.cells), step.y)
        assert learner.posterior is not None
        fast_rmse, paper_rmse = self._rmse(step.posterior), self._rmse(learner.posterior)
        row: dict[str, object] = {
            "n": step.n,
            "fast_refit": step.record.refit,
            "rmse_fast": fast_rmse,
            "rmse_paper": paper_rmse,
            "relative_difference": abs(fast_rmse - paper_rmse) / paper_rmse,
            "next_fast": step.choose(step.posterior),
            "next_paper": step.choose(learner.posterior),
            "paper_fit_seconds": record.seconds,
        }
        for name in HYPERPARAMETERS:
            row[f"fast_{name}"] = asdict(step.record.hyperparameters)[name]
            row[f"paper_{name}"] = asdict(record.hyperparameters)[name]
        self.rows.append(row)
        if self.progress is not None:
            self.progress(row)

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows)


def summary(points: pd.DataFrame) -> dict[str, float | int | bool]:
    """Part 4 over all shadow points (rows of every trial's shadow table)."""
    if points.empty:
        return {"points": 0, "within": 0, "share": float("nan"), "passed": False,
                "same_next": float("nan"), "worst": float("nan")}  # fmt: skip
    within = int((points["relative_difference"] <= TOLERANCE).sum())
    share = within / len(points)
    return {
        "points": len(points),
        "within": within,
        "share": share,
        "passed": share >= SHARE,
        "same_next": float((points["next_fast"] == points["next_paper"]).mean()),
        "worst": float(points["relative_difference"].max()),
    }


def by_trial(points: pd.DataFrame, keys: Sequence[str] = ("surface", "horizon")) -> pd.DataFrame:
    """Per (surface, horizon): points, share within tolerance, worst, next-cell agreement."""
    grouped = points.groupby(list(keys), sort=True)
    return pd.DataFrame(
        {
            "points": grouped.size(),
            "within_10pct": grouped["relative_difference"].apply(lambda s: (s <= TOLERANCE).mean()),
            "median_relative_difference": grouped["relative_difference"].median(),
            "worst_relative_difference": grouped["relative_difference"].max(),
            "same_next_cell": grouped.apply(
                lambda g: (g["next_fast"] == g["next_paper"]).mean(), include_groups=False
            ),
        }
    ).reset_index()
