"""Grid raveling, coordinates, Chebyshev squares and neighbourhoods (gpal.data.grid)."""

from __future__ import annotations

import numpy as np
import pytest

from gpal.data.grid import RAVEL_ORDER, Grid


@pytest.fixture
def grid34() -> Grid:
    """3 x 4 cells: x1 in {0, 1, 2}, x2 in {10, 11, 12, 13} (distinct axes catch swaps)."""
    return Grid(np.array([0.0, 1.0, 2.0]), np.array([10.0, 11.0, 12.0, 13.0]))


def test_raveling_is_c_order_x2_fastest(grid34: Grid) -> None:
    assert grid34.shape == (3, 4)
    assert grid34.size == 12
    assert grid34.index(0, 0) == 0
    assert grid34.index(0, 3) == 3
    assert grid34.index(1, 0) == 4
    assert grid34.index(2, 3) == 11
    for cell in range(grid34.size):
        assert grid34.index(*grid34.ij(cell)) == cell
    assert grid34.ij(6) == (1, 2)
    np.testing.assert_array_equal(grid34.ij_all[6], [1, 2])
    assert "i1 * n2 + i2" in RAVEL_ORDER


def test_coordinates_follow_the_lattice(grid34: Grid) -> None:
    coords = grid34.coords
    assert coords.shape == (12, 2)
    assert coords.dtype == np.float64
    np.testing.assert_array_equal(coords[0], [0.0, 10.0])
    np.testing.assert_array_equal(coords[1], [0.0, 11.0])  # x2 varies fastest
    np.testing.assert_array_equal(coords[4], [1.0, 10.0])
    np.testing.assert_array_equal(coords[11], [2.0, 13.0])
    assert grid34.dx == 1.0


def test_distances_are_euclidean(grid34: Grid) -> None:
    assert grid34.distance(0, 11) == pytest.approx(np.hypot(2, 3))
    assert grid34.distance(5, 5) == 0.0
    d = grid34.distances_from(5)
    assert d.shape == (12,)
    assert d[6] == pytest.approx(1.0)
    assert d[0] == pytest.approx(np.sqrt(2))


def test_within_is_a_clipped_chebyshev_square() -> None:
    grid = Grid(np.arange(5.0), np.arange(5.0))
    np.testing.assert_array_equal(np.sort(grid.within(0, 1)), [0, 1, 5, 6])
    np.testing.assert_array_equal(np.sort(grid.within(12, 1)), [6, 7, 8, 11, 12, 13, 16, 17, 18])
    assert len(grid.within(12, 2)) == 25
    assert len(grid.within(0, 2)) == 9
    assert len(grid.within(0, 10)) == 25
    np.testing.assert_array_equal(grid.within(7, None), np.arange(25))
    for cell in grid.within(4, 2):
        i1, i2 = grid.ij(int(cell))
        assert max(abs(i1 - 0), abs(i2 - 4)) <= 2


def test_neighbours_are_the_king_moves_ascending() -> None:
    grid = Grid(np.arange(5.0), np.arange(5.0))
    np.testing.assert_array_equal(grid.neighbours(12), [6, 7, 8, 11, 13, 16, 17, 18])
    np.testing.assert_array_equal(grid.neighbours(0), [1, 5, 6])
    np.testing.assert_array_equal(grid.neighbours(24), [18, 19, 23])
    np.testing.assert_array_equal(grid.neighbours(2), [1, 3, 6, 7, 8])
