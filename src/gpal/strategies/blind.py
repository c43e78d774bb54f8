"""Science-blind coverage paths: a fixed waypoint list driven in order (paper Fig. 2)."""

from __future__ import annotations

from typing import ClassVar

from gpal.data.grid import Grid
from gpal.strategies.base import Horizon, StepView


class WaypointPath:
    """Drive a precomputed waypoint list; the next target is the next unvisited waypoint."""

    science_driven: ClassVar[bool] = False

    def __init__(self, grid: Grid, horizon: Horizon) -> None:
        assert horizon is not None, "science-blind paths need an integer horizon"
        self.path = self.waypoints(grid, horizon)
        self._next = 0

    @staticmethod
    def waypoints(grid: Grid, horizon: int) -> list[int]:
        raise NotImplementedError

    def next_cell(self, view: StepView) -> int | None:
        while self._next < len(self.path) and view.visited[self.path[self._next]]:
            self._next += 1
        if self._next == len(self.path):
            return None
        return self.path[self._next]


def spiral_waypoints(grid: Grid, step: int) -> list[int]:
    """Square spiral from the centre cell outward, rings and waypoints ``step`` cells apart.

    Legs go +i1, +i2, -i1, -i2 with lengths 1, 1, 2, 2, 3, 3, ... (in units of
    ``step``); waypoints outside the grid are skipped, and the spiral stops once a
    whole ring lies outside.
    """
    n1, n2 = grid.shape
    i1, i2 = (n1 - 1) // 2, (n2 - 1) // 2
    path = [grid.index(i1, i2)]
    directions = ((1, 0), (0, 1), (-1, 0), (0, -1))
    leg, turn = 1, 0
    max_rings = max(n1, n2) // step + 1
    while leg <= 2 * max_rings + 1:
        for _ in range(2):
            d1, d2 = directions[turn % 4]
            for _ in range(leg):
                i1, i2 = i1 + d1 * step, i2 + d2 * step
                if 0 <= i1 < n1 and 0 <= i2 < n2:
                    path.append(grid.index(i1, i2))
            turn += 1
        leg += 1
    return path


def thinned_spiral_waypoints(grid: Grid, step: int) -> list[int]:
    """Every cell's spiral, thinned along the path (the authors' scripts' spiral, D23).

    The square spiral through every cell runs from the (x1 min, x2 min) corner inward,
    legs +i2, +i1, -i2, -i1 around each ring; every ``step``-th cell of it, counted from
    that corner, is kept, and the rover drives the kept cells from the centre outward.
    Rings stay 1 cell apart whatever ``step`` is, so the path holds about N / ``step``
    cells, against about N / ``step``^2 for :func:`spiral_waypoints`.
    """
    n1, n2 = grid.shape
    top, bottom, left, right = 0, n1 - 1, 0, n2 - 1
    inward: list[tuple[int, int]] = []
    while top <= bottom and left <= right:
        inward += [(top, i2) for i2 in range(left, right + 1)]
        inward += [(i1, right) for i1 in range(top + 1, bottom + 1)]
        if top < bottom:
            inward += [(bottom, i2) for i2 in range(right - 1, left - 1, -1)]
        if left < right:
            inward += [(i1, left) for i1 in range(bottom - 1, top, -1)]
        top, bottom, left, right = top + 1, bottom - 1, left + 1, right - 1
    return [grid.index(i1, i2) for i1, i2 in inward[::step]][::-1]


def boustrophedon_waypoints(grid: Grid, step: int) -> list[int]:
    """Lanes along x2, ``step`` cells apart, alternating direction, from (x1 min, x2 min)."""
    n1, n2 = grid.shape
    lane = list(range(0, n2, step))
    path: list[int] = []
    for k, i1 in enumerate(range(0, n1, step)):
        for i2 in lane if k % 2 == 0 else lane[::-1]:
            path.append(grid.index(i1, i2))
    return path
