"""GPAL: step one cell toward the highest posterior variance within the horizon."""

from __future__ import annotations

import numpy as np

from gpal.strategies.base import SciencePolicy, StepView, register


@register("gpal", horizons=("1", "3", "global"))
class VarianceSeekingStep(SciencePolicy):
    """r_Vmax = argmax_{unvisited r in horizon} Var[f(r)]; move ONE step toward it.

    The step goes to the unvisited 8-neighbour closest to r_Vmax (ties: lowest cell
    index). If every neighbour is visited, drive to the unvisited cell nearest the
    rover (ties toward r_Vmax). Horizon 1 is the paper's "NN", 3 its "local".
    """

    def next_cell(self, view: StepView) -> int | None:
        target = view.argmax_variance(view.unvisited(view.within_horizon()))
        free = view.unvisited(view.grid.neighbours(view.position))
        if free.size == 0 or target is None:
            return view.nearest_unvisited(toward=target)
        dist = np.round(view.grid.distances_from(target)[free], 9)
        return int(free[np.lexsort((free, dist))[0]])
