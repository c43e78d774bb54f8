"""The seed paper's scripts' GPAL "NN" and "local" (one code path, docs/algorithm.md D7):
the highest variance in a disk of radius h sqrt(3) dx, visited cells included, then one
step toward it. Not part of the paper's design (that is ``gpal``); it runs where the
reference comparison re-checks a claim with the scripts' choice."""

from __future__ import annotations

import math

import numpy as np

from gpal.strategies.base import StepView, register
from gpal.strategies.science import Variance


def disk(view: StepView, radius_squared: int) -> np.ndarray:
    """The cells whose offset (di, dj) from the rover, in cells, has di^2 + dj^2 <=
    ``radius_squared`` (the rover's cell included): exact on the grid's lattice."""
    offsets = view.grid.ij_all - np.asarray(view.grid.ij(view.here))
    return np.flatnonzero((offsets**2).sum(axis=1) <= radius_squared)


@register("gpal_disk", horizons=("3",))
class VarianceInDiskStep(Variance):
    """The scripts' rule, read from ``LBNN_GP_compare_activelearning.py``:

    - the target is the cell of widest predictive band (highest latent variance: the
      noise is one constant) among *every* cell within h sqrt(3) dx of the rover, visited
      ones included (the scripts score their whole disk);
    - the next sample is the cell of the 3 x 3 block around the rover (its own cell
      included: every cell within sqrt(3) dx) nearest the target; if that cell is
      visited, the disk's unvisited cell nearest to it instead;
    - with no unvisited cell in the disk, the unvisited cell nearest the rover (the
      script itself fails there: its loop over the block runs past its end).

    What is gpal's own, not the script's:

    - ties go to the lowest cell index (the script numbers cells with x1 varying fastest
      and takes its fallback's minimum in the order of a Python set);
    - the variance is the exact posterior's (the script's band comes from GPyTorch's
      ``fast_pred_var``, a Lanczos approximation of rank at most 100);
    - the trace's local columns (``rmse_local``, ``var_*_local``) are over the horizon
      square, as for every strategy, not over the disk;
    - a move can land outside the horizon square, within the disk (:meth:`reach`).
    """

    @staticmethod
    def reach(horizon: int) -> int:
        """The disk's half-width in whole cells: floor(h sqrt(3)), 5 at h = 3."""
        return math.isqrt(3 * horizon**2)

    def candidates(self, view: StepView) -> np.ndarray:
        assert self.horizon is not None  # declared horizons are whole cells
        return disk(view, 3 * self.horizon**2)

    def move(self, view: StepView, target: int | None) -> int | None:
        free = view.unvisited(self.candidates(view))
        if target is None or free.size == 0:
            return view.nearest_unvisited(toward=target)
        steps = disk(view, 3)
        to_target = np.round(view.grid.distances_from(target)[steps], 9)
        step = int(steps[np.lexsort((steps, to_target))[0]])
        if not view.visited[step]:
            return step
        from_step = np.round(view.grid.distances_from(step)[free], 9)
        return int(free[np.lexsort((free, from_step))[0]])
