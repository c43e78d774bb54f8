"""GPAL jump: drive straight to the highest posterior variance within the horizon."""

from __future__ import annotations

from gpal.strategies.base import register
from gpal.strategies.science import JumpToTarget, Variance


@register("gpal_jump", horizons=("1", "2", "3", "5", "7", "10", "global"))
class VarianceSeekingJump(Variance, JumpToTarget):
    """a = argmax_{unvisited r in horizon} Var[f(r)], else the nearest unvisited cell.

    The follow-up's distance-constrained policy; horizon ``global`` is its
    "conventional" policy.
    """
