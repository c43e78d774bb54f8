"""The regular grid a rover explores: cell indexing, coordinates and neighbourhoods.

Cells are numbered in C order over ``(i1, i2)``: ``cell = i1 * n2 + i2``, so ``x2``
varies fastest. ``i1`` indexes the ``x1`` axis and ``i2`` the ``x2`` axis. Every
strategy and every trace uses this one numbering.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

RAVEL_ORDER = "C order over (i1, i2): cell = i1 * n2 + i2; x2 varies fastest"


@dataclass(frozen=True)
class Grid:
    """A rectangular lattice of cells with coordinates ``x1[i1]``, ``x2[i2]``."""

    x1: np.ndarray
    x2: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return (len(self.x1), len(self.x2))

    @property
    def size(self) -> int:
        return len(self.x1) * len(self.x2)

    @property
    def dx(self) -> float:
        """Grid spacing along x1 (the two axes share one spacing for every surface)."""
        return float(self.x1[1] - self.x1[0]) if len(self.x1) > 1 else 1.0

    def index(self, i1: int, i2: int) -> int:
        return int(i1) * len(self.x2) + int(i2)

    def ij(self, cell: int) -> tuple[int, int]:
        i1, i2 = divmod(int(cell), len(self.x2))
        return i1, i2

    @cached_property
    def ij_all(self) -> np.ndarray:
        """(N, 2) integer lattice indices of every cell."""
        i1, i2 = np.meshgrid(np.arange(len(self.x1)), np.arange(len(self.x2)), indexing="ij")
        return np.column_stack([i1.ravel(), i2.ravel()])

    @cached_property
    def coords(self) -> np.ndarray:
        """(N, 2) float coordinates (x1, x2) of every cell."""
        g1, g2 = np.meshgrid(self.x1, self.x2, indexing="ij")
        return np.column_stack([g1.ravel(), g2.ravel()]).astype(np.float64)

    def distance(self, a: int, b: int) -> float:
        """Euclidean distance between two cells, in coordinate units."""
        return float(np.hypot(*(self.coords[a] - self.coords[b])))

    def distances_from(self, cell: int) -> np.ndarray:
        """Euclidean distance from ``cell`` to every cell."""
        d = self.coords - self.coords[cell]
        return np.hypot(d[:, 0], d[:, 1])

    def within(self, cell: int, horizon: int | None) -> np.ndarray:
        """Cells of the Chebyshev square of half-width ``horizon`` around ``cell``.

        ``horizon=None`` means global: every cell. The square is clipped to the grid
        and includes ``cell`` itself.
        """
        if horizon is None:
            return np.arange(self.size)
        i1, i2 = self.ij(cell)
        n1, n2 = self.shape
        r1 = np.arange(max(0, i1 - horizon), min(n1, i1 + horizon + 1))
        r2 = np.arange(max(0, i2 - horizon), min(n2, i2 + horizon + 1))
        return (r1[:, None] * n2 + r2[None, :]).ravel()

    def neighbours(self, cell: int) -> np.ndarray:
        """The up-to-8 cells adjacent to ``cell`` (king moves), ascending."""
        square = self.within(cell, 1)
        return square[square != cell]
