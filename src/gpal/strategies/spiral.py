"""Spiral coverage (science-blind)."""

from __future__ import annotations

from gpal.data.grid import Grid
from gpal.strategies.base import register
from gpal.strategies.blind import WaypointPath, spiral_waypoints


@register("spiral", horizons=("1", "2", "4"))
class Spiral(WaypointPath):
    """Square spiral from the grid centre outward, rings and waypoints h cells apart."""

    @staticmethod
    def waypoints(grid: Grid, horizon: int) -> list[int]:
        return spiral_waypoints(grid, horizon)
