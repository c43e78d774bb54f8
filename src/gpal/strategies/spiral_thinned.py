"""The authors' scripts' spiral (science-blind): every cell's spiral, thinned along the
path, so its rings stay 1 cell apart (docs/algorithm.md D23). Not part of the paper's
design (that is ``spiral``); it runs where the reference comparison needs gpal with the
scripts' choice."""

from __future__ import annotations

from gpal.data.grid import Grid
from gpal.strategies.base import register
from gpal.strategies.blind import WaypointPath, thinned_spiral_waypoints


@register("spiral_thinned", horizons=("1", "2", "4"))
class SpiralThinned(WaypointPath):
    """Every cell's spiral from the centre outward, every h-th cell of it kept."""

    @staticmethod
    def waypoints(grid: Grid, horizon: int) -> list[int]:
        return thinned_spiral_waypoints(grid, horizon)
