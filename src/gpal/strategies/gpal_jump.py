"""GPAL jump: drive straight to the highest posterior variance within the horizon."""

from __future__ import annotations

from typing import ClassVar

from gpal.grid import Grid
from gpal.strategies.base import Horizon, StepView, register


@register("gpal_jump", horizons=("1", "2", "3", "5", "7", "10", "global"), allows_global=True)
class VarianceSeekingJump:
    """a = argmax_{unvisited r in horizon} Var[f(r)], else the nearest unvisited cell.

    The follow-up's distance-constrained policy; horizon ``global`` is its
    "conventional" policy.
    """

    science_driven: ClassVar[bool] = True

    def __init__(self, grid: Grid, horizon: Horizon) -> None:
        self.grid = grid
        self.horizon = horizon

    def next_cell(self, view: StepView) -> int | None:
        target = view.argmax_variance(view.unvisited(view.within_horizon()))
        return target if target is not None else view.nearest_unvisited()
