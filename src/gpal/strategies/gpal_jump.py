"""GPAL jump: drive straight to the highest posterior variance within the horizon."""

from __future__ import annotations

from gpal.strategies.base import SciencePolicy, StepView, register


@register("gpal_jump", horizons=("1", "2", "3", "5", "7", "10", "global"))
class VarianceSeekingJump(SciencePolicy):
    """a = argmax_{unvisited r in horizon} Var[f(r)], else the nearest unvisited cell.

    The follow-up's distance-constrained policy; horizon ``global`` is its
    "conventional" policy.
    """

    def next_cell(self, view: StepView) -> int | None:
        target = view.argmax_variance(view.unvisited(view.within_horizon()))
        return target if target is not None else view.nearest_unvisited()
