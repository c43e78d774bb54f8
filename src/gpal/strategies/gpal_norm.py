"""GPAL norm: drive straight to the unvisited cell of most posterior sd per unit distance."""

from __future__ import annotations

import numpy as np

from gpal.strategies.base import SciencePolicy, StepView, register


@register("gpal_norm", horizons=("global",))
class DistanceNormalizedVariance(SciencePolicy):
    """a = argmax_{unvisited r} sigma(r) / ||r - p||, sigma the latent posterior sd and p
    the rover's position (Euclidean distance); ties go to the lowest cell index.

    The follow-up's distance-normalized policy. It weighs every unvisited cell, so its
    only horizon is ``global``. (The scripts scored the width of the noisy predictive
    band instead, docs/algorithm.md D16.)
    """

    def next_cell(self, view: StepView) -> int | None:
        free = np.sort(view.unvisited(view.within_horizon()))
        if free.size == 0:
            return None
        assert view.variance is not None, "this strategy needs the posterior"
        sd = np.sqrt(np.maximum(view.variance[free], 0.0))
        return int(free[int(np.argmax(sd / view.grid.distances_from(view.position)[free]))])
