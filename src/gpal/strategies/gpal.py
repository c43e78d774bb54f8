"""GPAL: step one cell toward the highest posterior variance within the horizon."""

from __future__ import annotations

from gpal.strategies.base import register
from gpal.strategies.science import StepTowardTarget, Variance


@register("gpal", horizons=("1", "3", "global"))
class VarianceSeekingStep(Variance, StepTowardTarget):
    """r_Vmax = argmax_{unvisited r in horizon} Var[f(r)]; move ONE step toward it.

    The step goes to the unvisited 8-neighbour closest to r_Vmax (ties: lowest cell
    index). If every neighbour is visited, drive to the unvisited cell nearest the
    rover (ties toward r_Vmax). Horizon 1 is the paper's "NN", 3 its "local".
    """
