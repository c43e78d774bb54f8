"""Science-driven strategies as two choices: what they score and how they move.

A science policy scores the unvisited cells inside its horizon (an *acquisition*: the
posterior variance, the posterior sd per unit distance, ...), takes the best-scoring
cell as its target (ties: the lowest cell index), and then *moves*: one step toward the
target, or straight to it. A strategy is one acquisition and one movement, e.g.::

    class VarianceSeekingJump(Variance, JumpToTarget): ...

so a new acquisition is one small class with a :meth:`SciencePolicy.score` method.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from gpal.data.grid import Grid
from gpal.strategies.base import Horizon, StepView, StrategyError


class SciencePolicy:
    """Base of the science-driven strategies: they start with the initial random walk,
    then move on the posterior's score of the unvisited cells within their horizon."""

    science_driven: ClassVar[bool] = True

    def __init__(self, grid: Grid, horizon: Horizon) -> None:
        self.grid = grid
        self.horizon = horizon

    def score(self, view: StepView, cells: np.ndarray) -> np.ndarray:
        """The acquisition: one score per cell of ``cells`` (sorted, unvisited, inside
        the horizon); the highest is the target."""
        raise NotImplementedError

    def move(self, view: StepView, target: int | None) -> int | None:
        """The movement: the next cell given the target (None: no unvisited cell is
        inside the horizon)."""
        raise NotImplementedError

    @staticmethod
    def reach(horizon: int) -> int:
        """How many cells along an axis a move may go from the rover, besides a drive to
        the nearest unvisited cell: the horizon square's half-width, unless the policy's
        horizon is another shape (the contract test checks every move against it)."""
        return horizon

    def candidates(self, view: StepView) -> np.ndarray:
        """The cells the target is chosen from: the unvisited cells inside the horizon."""
        return view.unvisited(view.within_horizon())

    def target(self, view: StepView) -> int | None:
        """The candidate cell of highest score (:meth:`candidates`, lowest index on ties),
        or None if there is no candidate."""
        cells = np.sort(self.candidates(view))
        if cells.size == 0:
            return None
        scores = np.asarray(self.score(view, cells), dtype=float)
        if scores.shape != cells.shape:
            raise StrategyError(
                f"score returned {scores.size} values for {cells.size} cells: return one "
                "score per cell"
            )
        if np.isnan(scores).any():  # argmax would take the first NaN: cell order, not science
            raise StrategyError(
                f"score returned NaN for {int(np.isnan(scores).sum())} of {cells.size} cells: "
                "return a number for every cell (-inf for one never to choose)"
            )
        return int(cells[int(np.argmax(scores))])

    def next_cell(self, view: StepView) -> int | None:
        return self.move(view, self.target(view))


# --- acquisitions: what a policy scores ------------------------------------------------


def posterior_variance(view: StepView) -> np.ndarray:
    """The latent posterior variance at every cell (science-driven views carry it)."""
    assert view.variance is not None, "this strategy needs the posterior"
    return view.variance


class Variance(SciencePolicy):
    """Score Var[f(r)], the latent posterior variance."""

    def score(self, view: StepView, cells: np.ndarray) -> np.ndarray:
        return posterior_variance(view)[cells]


class SdPerDistance(SciencePolicy):
    """Score sigma(r) / ||r - p||: the latent posterior sd per unit (Euclidean) distance
    from the rover's position p."""

    def score(self, view: StepView, cells: np.ndarray) -> np.ndarray:
        sd = np.sqrt(np.maximum(posterior_variance(view)[cells], 0.0))
        return sd / view.grid.distances_from(view.here)[cells]


# --- movements: how a policy gets there ------------------------------------------------


class StepTowardTarget(SciencePolicy):
    """Move ONE step: to the unvisited 8-neighbour closest to the target (ties: lowest
    cell index). Boxed in (every neighbour visited) or without a target, drive to the
    unvisited cell nearest the rover (ties toward the target)."""

    def move(self, view: StepView, target: int | None) -> int | None:
        free = view.unvisited(view.grid.neighbours(view.here))
        if free.size == 0 or target is None:
            return view.nearest_unvisited(toward=target)
        dist = np.round(view.grid.distances_from(target)[free], 9)
        return int(free[np.lexsort((free, dist))[0]])


class JumpToTarget(SciencePolicy):
    """Drive straight to the target; without one, to the unvisited cell nearest the rover."""

    def move(self, view: StepView, target: int | None) -> int | None:
        return target if target is not None else view.nearest_unvisited()
