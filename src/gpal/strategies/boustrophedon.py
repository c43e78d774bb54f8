"""Boustrophedon (lawn-mower) coverage (science-blind)."""

from __future__ import annotations

from gpal.data.grid import Grid
from gpal.strategies.base import register
from gpal.strategies.blind import WaypointPath, boustrophedon_waypoints


@register("boustrophedon", horizons=("1", "2", "5", "10"))
class Boustrophedon(WaypointPath):
    """Lanes along x2, h cells apart, waypoints h apart, alternating, from the (min, min) corner."""

    @staticmethod
    def waypoints(grid: Grid, horizon: int) -> list[int]:
        return boustrophedon_waypoints(grid, horizon)
