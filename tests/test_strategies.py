"""Strategies: the registry, horizons, StepView helpers, and every strategy in a trial.

The spiral and boustrophedon orders below were derived by hand from docs/algorithm.md and
the docstrings of ``strategies/blind.py`` (cell = i1 * n2 + i2; the spiral starts at
the centre ((n - 1) // 2, (n - 1) // 2) and runs legs +i1, +i2, -i1, -i2 of 1, 1, 2,
2, ... steps of h cells, skipping waypoints off the grid; boustrophedon lanes run along
x2 at i1 = 0, h, 2h, ..., alternating direction from (x1 min, x2 min)).
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from workflow_runs import gpal_in_process, run_gpal

from gpal.data.grid import Grid
from gpal.data.surfaces import Surface
from gpal.gp.schedule import FitSettings
from gpal.strategies import (
    REGISTRY,
    StepView,
    Strategy,
    StrategyError,
    get_info,
    load_plugin,
    make_strategy,
    parse_horizon,
    register,
)
from gpal.strategies.blind import (
    boustrophedon_waypoints,
    spiral_waypoints,
    thinned_spiral_waypoints,
)
from gpal.traces.checks import trace_problem
from gpal.traces.schema import TIMING_COLUMNS
from gpal.traces.storage import write_surface, write_trace
from gpal.trial.simulate import TrialConfig, run_trial

# --- hand-derived blind paths -------------------------------------------------------


def _legs(*legs: list[int]) -> list[int]:
    """Concatenate a path written one leg (or lane) per line."""
    return [cell for leg in legs for cell in leg]


SPIRAL = {
    # 5 x 5, h = 1: centre 12 = (2, 2), then legs +i1, +i2, -i1, -i2 of 1, 1, 2, 2, ...;
    # the length-5 legs run off the grid after their in-grid cells.
    (5, 5, 1): _legs(
        [12],
        [17],  # +i1 1
        [18],  # +i2 1
        [13, 8],  # -i1 2
        [7, 6],  # -i2 2
        [11, 16, 21],  # +i1 3
        [22, 23, 24],  # +i2 3
        [19, 14, 9, 4],  # -i1 4
        [3, 2, 1, 0],  # -i2 4
        [5, 10, 15, 20],  # +i1 5 (the fifth step leaves the grid; +i2 5 is all outside)
    ),
    # 5 x 5, h = 2: rows/columns {0, 2, 4} only.
    (5, 5, 2): [12, 22, 24, 14, 4, 2, 0, 10, 20],
    # 7 x 7, h = 2: centre (3, 3) = 24; rings at offset 2 only (offset 4 is off the grid).
    (7, 7, 2): [24, 38, 40, 26, 12, 10, 8, 22, 36],
    # 7 x 7, h = 4: the first ring is already outside, only the centre remains.
    (7, 7, 4): [24],
    # 3 x 5, h = 1 (non-square): centre (1, 2) = 7; legs leave the grid along i1 early.
    (3, 5, 1): [7, 12, 13, 8, 3, 2, 1, 6, 11, 14, 9, 4, 0, 5, 10],
}

THINNED_SPIRAL = {
    # 5 x 5, h = 1: every cell from the (0, 0) corner inward (row 0, column 4, row 4 back,
    # column 0 up, then the inner ring, then the centre), driven from the centre outward.
    (5, 5, 1): _legs(
        [12],
        [11, 16, 17, 18, 13, 8, 7, 6],  # the inner ring, reversed
        [5, 10, 15, 20, 21, 22, 23, 24, 19, 14, 9, 4, 3, 2, 1, 0],  # the outer ring, reversed
    ),
    # h = 2: every 2nd cell of that inward spiral from the corner (rings stay 1 cell apart).
    (5, 5, 2): [12, 16, 18, 8, 6, 10, 20, 22, 24, 14, 4, 2, 0],
    # 3 x 5 (non-square): the inner "ring" is the middle row's cells 6, 7, 8 only.
    (3, 5, 1): [8, 7, 6, 5, 10, 11, 12, 13, 14, 9, 4, 3, 2, 1, 0],
}

BOUSTROPHEDON = {
    (5, 5, 1): _legs(
        [0, 1, 2, 3, 4],  # i1 = 0, x2 ascending
        [9, 8, 7, 6, 5],  # i1 = 1, descending
        [10, 11, 12, 13, 14],
        [19, 18, 17, 16, 15],
        [20, 21, 22, 23, 24],
    ),
    (5, 5, 2): [0, 2, 4, 14, 12, 10, 20, 22, 24],
    (7, 7, 2): _legs([0, 2, 4, 6], [20, 18, 16, 14], [28, 30, 32, 34], [48, 46, 44, 42]),
    (7, 7, 5): [0, 5, 40, 35],
    (3, 5, 2): [0, 2, 4, 14, 12, 10],
}


def _grid(n1: int, n2: int) -> Grid:
    return Grid(np.linspace(-1, 1, n1), np.linspace(-1, 1, n2))


@pytest.mark.parametrize("key", sorted(SPIRAL))
def test_spiral_waypoints_exact(key: tuple[int, int, int]) -> None:
    n1, n2, h = key
    assert spiral_waypoints(_grid(n1, n2), h) == SPIRAL[key]


@pytest.mark.parametrize("key", sorted(THINNED_SPIRAL))
def test_thinned_spiral_waypoints_exact(key: tuple[int, int, int]) -> None:
    n1, n2, h = key
    assert thinned_spiral_waypoints(_grid(n1, n2), h) == THINNED_SPIRAL[key]


@pytest.mark.parametrize("key", sorted(BOUSTROPHEDON))
def test_boustrophedon_waypoints_exact(key: tuple[int, int, int]) -> None:
    n1, n2, h = key
    assert boustrophedon_waypoints(_grid(n1, n2), h) == BOUSTROPHEDON[key]


@pytest.mark.parametrize(
    ("strategy", "h", "expected"),
    [
        ("spiral", "1", SPIRAL[(5, 5, 1)]),
        ("spiral", "2", SPIRAL[(5, 5, 2)]),
        ("boustrophedon", "1", BOUSTROPHEDON[(5, 5, 1)]),
        ("boustrophedon", "2", BOUSTROPHEDON[(5, 5, 2)]),
    ],
)
def test_blind_trial_visits_the_exact_order(
    make_surface: Callable[..., Surface],
    cheap_fit: FitSettings,
    strategy: str,
    h: str,
    expected: list[int],
) -> None:
    surface = make_surface(5)
    trace = run_trial(
        surface, TrialConfig("tiny", strategy, h, seed=0, budget_fraction=1.0, fit=cheap_fit)
    )
    assert trace["cell"].tolist() == expected
    assert len(trace) == len(expected)


def test_blind_path_is_cut_by_the_budget(
    make_surface: Callable[..., Surface], cheap_fit: FitSettings
) -> None:
    trace = run_trial(make_surface(5), TrialConfig("tiny", "spiral", "1", seed=0, fit=cheap_fit))
    assert trace["cell"].tolist() == SPIRAL[(5, 5, 1)][:13]  # ceil(25 / 2)


def test_blind_strategy_ends_with_its_path() -> None:
    grid = _grid(5, 5)
    strategy = make_strategy("boustrophedon", grid, 2)
    visited = np.zeros(grid.size, bool)
    seen = []
    while (cell := strategy.next_cell(StepView(grid, 0, visited, 2))) is not None:
        seen.append(cell)
        visited[cell] = True
    assert seen == BOUSTROPHEDON[(5, 5, 2)]


def test_blind_strategy_skips_already_visited_waypoints() -> None:
    grid = _grid(5, 5)
    strategy = make_strategy("boustrophedon", grid, 1)
    visited = np.zeros(grid.size, bool)
    visited[[0, 1]] = True
    assert strategy.next_cell(StepView(grid, 0, visited, 1)) == 2


# --- registry and horizons -----------------------------------------------------------


def test_registry_holds_the_four_strategies_and_their_paper_horizons() -> None:
    assert set(REGISTRY) >= {"gpal", "gpal_jump", "spiral", "boustrophedon"}
    assert tuple(REGISTRY["gpal"].horizons) == ("1", "3", "global")
    assert tuple(REGISTRY["gpal_jump"].horizons) == ("1", "2", "3", "5", "7", "10", "global")
    assert tuple(REGISTRY["spiral"].horizons) == ("1", "2", "4")
    assert tuple(REGISTRY["boustrophedon"].horizons) == ("1", "2", "5", "10")
    assert not REGISTRY["spiral"].allows_global and REGISTRY["gpal"].allows_global
    assert REGISTRY["gpal"].factory.science_driven
    assert not REGISTRY["spiral"].factory.science_driven


def test_registry_refuses_duplicates() -> None:
    before = dict(REGISTRY)

    class Dummy:
        """A throwaway strategy."""

        science_driven = False

        def next_cell(self, view: StepView) -> int | None:
            return None

    try:
        register("test_dummy_strategy", horizons=("1",))(Dummy)
        assert REGISTRY["test_dummy_strategy"].factory is Dummy
        with pytest.raises(StrategyError, match="registered twice"):
            register("test_dummy_strategy", horizons=("1",))(Dummy)
        with pytest.raises(StrategyError, match="registered twice"):
            register("gpal", horizons=("1",))(Dummy)
        assert REGISTRY["gpal"].factory is before["gpal"].factory
    finally:
        REGISTRY.pop("test_dummy_strategy", None)
    assert before == REGISTRY


def test_unknown_strategy_lists_the_known_ones() -> None:
    with pytest.raises(StrategyError) as err:
        get_info("zigzag")
    message = str(err.value)
    assert "\n" not in message
    for name in ("boustrophedon", "gpal", "gpal_jump", "spiral"):
        assert name in message


@pytest.mark.parametrize(
    ("strategy", "text", "expected"),
    [
        ("gpal", "1", 1),
        ("gpal", 3, 3),
        ("gpal", "global", None),
        ("gpal_jump", "global", None),
        ("spiral", "4", 4),
        ("boustrophedon", "10", 10),
    ],
)
def test_parse_horizon_accepts(strategy: str, text: str | int, expected: int | None) -> None:
    assert parse_horizon(strategy, text) == expected


@pytest.mark.parametrize(
    ("strategy", "text"),
    [
        ("gpal", "0"),
        ("gpal", "-1"),
        ("gpal", "1.5"),
        ("gpal", "two"),
        ("gpal", ""),
        ("gpal_jump", "-3"),
        ("spiral", "global"),
        ("boustrophedon", "global"),
        ("spiral", "0"),
        ("boustrophedon", "2.0"),
        # one horizon, one spelling: it names trace files and database keys
        ("gpal", "03"),
        ("gpal", "+3"),
        ("gpal", " 3 "),
    ],
)
def test_parse_horizon_rejects(strategy: str, text: str) -> None:
    with pytest.raises(StrategyError) as err:
        parse_horizon(strategy, text)
    message = str(err.value)
    assert "\n" not in message
    assert strategy in message
    assert "positive integer" in message
    assert ("or 'global'" in message) == REGISTRY[strategy].allows_global


@pytest.mark.parametrize("strategy", sorted(REGISTRY))
def test_parse_horizon_accepts_exactly_the_declared_horizons(strategy: str) -> None:
    """Every declared horizon parses; a well-formed one it does not declare is refused."""
    declared = REGISTRY[strategy].horizons
    for text in declared:
        assert parse_horizon(strategy, text) == (None if text == "global" else int(text))
    whole = [int(h) for h in declared if h != "global"]
    undeclared = [str(max(whole, default=0) + 1)] + ([] if "global" in declared else ["global"])
    for text in undeclared:
        with pytest.raises(StrategyError) as err:
            parse_horizon(strategy, text)
        assert "\n" not in str(err.value) and strategy in str(err.value)
        for listed in declared:
            assert listed in str(err.value)


def test_register_refuses_malformed_or_repeated_horizons() -> None:
    for horizons in ((), ("03",), ("1", "1"), ("-2",), ("all",)):
        with pytest.raises(StrategyError, match="declares horizons"):
            register("test_bad_horizons", horizons=horizons)
    assert "test_bad_horizons" not in REGISTRY


# --- StepView helpers ----------------------------------------------------------------


def _view(
    position: int,
    visited: list[int],
    horizon: int | None = None,
    variance: np.ndarray | None = None,
    n: int = 5,
) -> StepView:
    grid = _grid(n, n)
    mask = np.zeros(grid.size, bool)
    mask[visited] = True
    mean = None if variance is None else np.zeros(grid.size)
    return StepView(grid, position, mask, horizon, mean, variance)


def _peak(cell: int, n: int = 25) -> np.ndarray:
    var = np.linspace(0.1, 0.2, n)  # a gentle ramp so only the peak decides
    var[cell] = 1.0
    return var


def test_nearest_unvisited_ties_lowest_index_then_toward() -> None:
    view = _view(12, [12])
    # 7, 11, 13, 17 are all one dx away: lowest index wins without a target
    assert view.nearest_unvisited() == 7
    # toward corner 24 = (4, 4): 13 and 17 are both sqrt(5) from it, 13 is lower
    assert view.nearest_unvisited(toward=24) == 13
    # toward corner 0 = (0, 0): 7 and 11 tie, 7 is lower
    assert view.nearest_unvisited(toward=0) == 7
    # toward 20 = (4, 0): 11 and 17 tie at sqrt(5), 11 is lower
    assert view.nearest_unvisited(toward=20) == 11
    assert _view(0, list(range(25))).nearest_unvisited() is None


def test_nearest_unvisited_measures_true_distance() -> None:
    # from corner 0 with the 2 x 2 block visited: 2 and 10 are 2 dx away, 7 and 11 sqrt(5)
    view = _view(0, [0, 1, 5, 6])
    assert view.nearest_unvisited() == 2
    assert view.nearest_unvisited(toward=20) == 10


def test_the_target_is_the_best_score_lowest_index_on_ties() -> None:
    """A science policy's target: the unvisited cell of highest score in its horizon."""
    policy = make_strategy("gpal_jump", _grid(5, 5), None)
    assert policy.target(_view(12, [12], variance=np.full(25, 0.5))) == 0  # type: ignore[attr-defined]
    assert policy.target(_view(12, [0, 1, 12], variance=np.full(25, 0.5))) == 2  # type: ignore[attr-defined]
    assert policy.target(_view(12, [12], variance=_peak(20))) == 20  # type: ignore[attr-defined]
    assert policy.target(_view(12, list(range(25)), variance=_peak(20))) is None  # type: ignore[attr-defined]


# --- gpal and gpal_jump decisions on hand-made posteriors ----------------------------


def _decide(strategy: str, view: StepView) -> int | None:
    return make_strategy(strategy, view.grid, view.horizon).next_cell(view)


def test_gpal_steps_to_the_neighbour_closest_to_the_peak() -> None:
    assert _decide("gpal", _view(12, [12], None, _peak(24))) == 18
    assert _decide("gpal", _view(12, [12], None, _peak(22))) == 17
    # 18 visited: 13 and 17 tie at sqrt(5) from 24, lowest index wins
    assert _decide("gpal", _view(12, [12, 18], None, _peak(24))) == 13


def test_gpal_horizon_limits_the_target() -> None:
    var = _peak(24)
    var[6] = 0.9  # best inside the 3 x 3 square around 12
    assert _decide("gpal", _view(12, [12], 1, var)) == 6
    assert _decide("gpal", _view(12, [12], None, var)) == 18


def test_gpal_boxed_in_drives_to_nearest_unvisited_toward_the_peak() -> None:
    visited = [0, 1, 5, 6]
    assert _decide("gpal", _view(0, visited, None, _peak(20))) == 10
    assert _decide("gpal", _view(0, visited, None, _peak(4))) == 2


def test_gpal_jump_drives_to_the_peak_within_its_horizon() -> None:
    var = _peak(24)
    var[8] = 0.9
    assert _decide("gpal_jump", _view(12, [12], None, var)) == 24
    assert _decide("gpal_jump", _view(12, [12], 1, var)) == 8
    assert _decide("gpal_jump", _view(12, [12], 2, var)) == 24


def test_gpal_jump_with_an_exhausted_horizon_drives_to_nearest_unvisited() -> None:
    square = [6, 7, 8, 11, 12, 13, 16, 17, 18]
    # 2, 10, 14, 22 are all 2 dx away; the lowest index wins
    assert _decide("gpal_jump", _view(12, square, 1, _peak(24))) == 2


def test_gpal_norm_drives_to_the_most_sd_per_unit_distance() -> None:
    """sigma(r) / ||r - p||: a near cell of moderate variance beats a far one of high."""
    var = np.full(25, 0.01)
    var[24], var[13] = 1.0, 0.3  # from 12: sd 1 at 2 sqrt(2) cells, sd 0.55 at 1 cell
    assert _decide("gpal_norm", _view(12, [12], None, var)) == 13
    var[13] = 0.1  # sd 0.32 per cell < 1 / (2 sqrt(2)) = 0.35 per cell
    assert _decide("gpal_norm", _view(12, [12], None, var)) == 24
    tied = np.full(25, 0.5)  # 7, 11, 13, 17 tie at one cell: the lowest index
    assert _decide("gpal_norm", _view(12, [12], None, tied)) == 7
    assert _decide("gpal_norm", _view(12, list(range(25)), None, tied)) is None


# --- every strategy x every paper horizon in a real (tiny) trial -----------------------

CASES = [(name, h) for name in sorted(REGISTRY) for h in REGISTRY[name].horizons]


def _cheb(grid: Grid, a: int, b: int) -> int:
    (a1, a2), (b1, b2) = grid.ij(a), grid.ij(b)
    return max(abs(a1 - b1), abs(a2 - b2))


def _nearest_distance(grid: Grid, position: int, visited: set[int]) -> float:
    free = np.array([c for c in range(grid.size) if c not in visited])
    return float(np.min(grid.distances_from(position)[free]))


def _check_moves(trace: pd.DataFrame, grid: Grid, horizon: int | None, jump: bool) -> int:
    """Assert each move's rule; return how many moves took the no-free-cell fallback."""
    cells = trace["cell"].tolist()
    fallbacks = 0
    for k in range(1, len(cells)):
        prev, cell, visited = cells[k - 1], cells[k], set(cells[:k])
        explore = trace["phase"].iloc[k] == "explore"
        if jump and explore:
            area = set(grid.within(prev, horizon).tolist())
        else:  # the initial walk and gpal both move to an 8-neighbour
            area = set(grid.neighbours(prev).tolist())
        if area - visited:
            if jump and explore:
                assert cell in area, f"move {k}: {prev} -> {cell} leaves horizon {horizon}"
            else:
                assert _cheb(grid, prev, cell) == 1, f"move {k}: {prev} -> {cell} not 1 step"
        else:
            fallbacks += 1
            got = grid.distance(prev, cell)
            assert got == pytest.approx(_nearest_distance(grid, prev, visited)), k
    return fallbacks


def _nearest(grid: Grid, prev: int, cell: int, visited: set[int]) -> bool:
    """Whether ``cell`` is an unvisited cell nearest ``prev`` (the fallback every strategy
    may take when its own rule has no cell to offer)."""
    return grid.distance(prev, cell) == pytest.approx(_nearest_distance(grid, prev, visited))


def _check_contract_moves(
    trace: pd.DataFrame, grid: Grid, horizon: int | None, reach: Callable[[int], int]
) -> None:
    """The moves every science-driven strategy makes, whatever its rule: the initial walk
    steps to an unvisited 8-neighbour (else the nearest unvisited cell); after it, each
    move lands inside the square of half-width ``reach(horizon)`` around the rover (the
    horizon square, for a square horizon), or on the nearest unvisited cell."""
    cells = trace["cell"].tolist()
    square = None if horizon is None else reach(horizon)
    for k in range(1, len(cells)):
        prev, cell, visited = cells[k - 1], cells[k], set(cells[:k])
        if trace["phase"].iloc[k] == "explore":
            inside = cell in set(grid.within(prev, square).tolist())
            assert inside or _nearest(grid, prev, cell, visited), f"move {k}: {prev} -> {cell}"
        else:
            free = set(grid.neighbours(prev).tolist()) - visited
            assert cell in free if free else _nearest(grid, prev, cell, visited), k


def _data(trace: pd.DataFrame) -> pd.DataFrame:
    return trace.drop(columns=[c for c in TIMING_COLUMNS if c in trace.columns])


class Recorded:
    """A strategy that records every decision of the one it wraps: the visited mask it
    saw and the cell it chose."""

    def __init__(self, inner: Strategy) -> None:
        self.inner = inner
        self.name = inner.name
        self.science_driven = inner.science_driven
        self.decisions: list[tuple[np.ndarray, int | None]] = []
        self.drew = False  # whether it drew from the trial's generator

    def next_cell(self, view: StepView) -> int | None:
        assert view.rng is not None  # every decision of a trial has its generator
        state = view.rng.bit_generator.state
        cell = self.inner.next_cell(view)
        self.drew |= view.rng.bit_generator.state != state
        self.decisions.append((view.visited.copy(), cell))
        return cell


def assert_meets_the_contract(
    strategy: str, h: str, surface: Surface, fit: FitSettings, out: Path
) -> None:
    """The contract of any registered strategy at a horizon it declares: every decision
    is an unvisited cell of the grid or None; the trial samples exactly those decisions
    (after the initial walk of a science-driven strategy) and never resamples; it runs
    its budget unless the strategy ends it; a science-driven strategy moves as
    :func:`_check_contract_moves` says; the same seed gives the same trace; a strategy
    that draws from the trial's generator (``view.rng``) takes another path for another
    seed; and the trace passes the trace checks (`gpal check-traces`)."""
    info = REGISTRY[strategy]
    built: list[Recorded] = []

    def recorded(grid: Grid, horizon: int | None) -> Recorded:
        built.append(Recorded(info.factory(grid, horizon)))
        return built[-1]

    config = TrialConfig(surface.name, strategy, h, seed=1, n0=5, fit=fit)
    REGISTRY[strategy] = replace(info, factory=recorded)
    try:
        trace = run_trial(surface, config)
    finally:
        REGISTRY[strategy] = info
    (strategy_run,) = built
    cells = trace["cell"].to_numpy()
    n_max = math.ceil(surface.size / 2)

    for k, (visited, cell) in enumerate(strategy_run.decisions):
        assert cell is None or (0 <= cell < surface.size and not visited[cell]), (k, cell)
    decided = [cell for _, cell in strategy_run.decisions if cell is not None]
    walked = config.n0 if info.factory.science_driven else 0
    assert cells[walked:].tolist() == decided
    assert len(set(cells.tolist())) == len(trace)  # never resamples
    assert len(trace) == n_max or strategy_run.decisions[-1][1] is None
    np.testing.assert_array_equal(trace["x1"], surface.grid.coords[cells, 0])
    np.testing.assert_array_equal(trace["x2"], surface.grid.coords[cells, 1])
    np.testing.assert_array_equal(trace["step"], np.arange(len(trace)))
    assert trace["rmse_true"].notna().any()  # at least one model was fitted
    if info.factory.science_driven:
        reach = getattr(info.factory, "reach", lambda horizon: horizon)
        _check_contract_moves(trace, surface.grid, parse_horizon(strategy, h), reach)
    pd.testing.assert_frame_equal(_data(run_trial(surface, config)), _data(trace))
    if strategy_run.drew:  # its own choices follow the seed
        other = run_trial(surface, replace(config, seed=2))
        assert other["cell"].iloc[walked:].tolist() != cells[walked:].tolist()
    write_trace(trace, out, {**config.as_dict(), "surface_info": surface.describe()})
    assert trace_problem(out) is None


@pytest.mark.parametrize(("strategy", "h"), CASES)
def test_every_registered_strategy_meets_the_contract(
    make_surface: Callable[..., Surface],
    cheap_fit: FitSettings,
    tmp_path: Path,
    strategy: str,
    h: str,
) -> None:
    """Every strategy in the registry at every horizon it declares."""
    assert_meets_the_contract(strategy, h, make_surface(7), cheap_fit, tmp_path / "trace.parquet")


def test_every_strategy_decides_an_unvisited_cell_or_none() -> None:
    """Every registered strategy at every declared horizon, straight from a view: on a
    random posterior and visited set its cell is an unvisited cell of the grid, and with
    every cell visited it has none."""
    grid = _grid(6, 5)
    rng = np.random.default_rng(0)
    for strategy, h in CASES:
        horizon = parse_horizon(strategy, h)
        for _ in range(5):
            visited = rng.random(grid.size) < 0.6
            position = int(rng.choice(np.flatnonzero(visited)))
            view = StepView(
                grid, position, visited, horizon, rng.random(grid.size), rng.random(grid.size)
            )
            cell = make_strategy(strategy, grid, horizon).next_cell(view)
            assert cell is None or (0 <= cell < grid.size and not visited[cell]), (strategy, h)
        full = StepView(
            grid, 0, np.ones(grid.size, bool), horizon, np.zeros(grid.size), np.ones(grid.size)
        )
        assert make_strategy(strategy, grid, horizon).next_cell(full) is None, (strategy, h)


#: A plugin file as a user writes one: a new acquisition (the posterior mean's distance
#: from the field's middle value) is one small class on top of a movement, and a
#: science-blind path the other kind.
PLUGIN = '''
import numpy as np

from gpal.strategies import JumpToTarget, SciencePolicy, StepView, register


class MeanAboveMedian(SciencePolicy):
    """Score how far the posterior mean lies above its median over the candidates."""

    def score(self, view: StepView, cells: np.ndarray) -> np.ndarray:
        assert view.mean is not None
        return view.mean[cells] - np.median(view.mean[cells])


@register("contract_plugin_high", horizons=("2", "global"))
class HighMeanJump(MeanAboveMedian, JumpToTarget):
    """Jump to the highest posterior mean within the horizon."""


@register("contract_plugin_rows", horizons=("1", "3"))
class EveryOtherCell:
    """Science-blind: every h-th cell in index order, then stop."""

    science_driven = False

    def __init__(self, grid, horizon):
        self.path = list(range(0, grid.size, horizon))

    def next_cell(self, view: StepView) -> int | None:
        return next((c for c in self.path if not view.visited[c]), None)

'''


@pytest.fixture
def plugin_file(tmp_path: Path) -> Iterator[Path]:
    """:data:`PLUGIN` written to a file and registered the one way plugins are (its
    strategies leave the registry afterwards)."""
    path = tmp_path / "my_strategies.py"
    path.write_text(PLUGIN)
    before = set(REGISTRY)
    try:
        yield path
    finally:
        for name in set(REGISTRY) - before:
            del REGISTRY[name]


def test_a_plugin_strategy_meets_the_contract(
    plugin_file: Path,
    make_surface: Callable[..., Surface],
    cheap_fit: FitSettings,
    tmp_path: Path,
) -> None:
    """The contract runs, unchanged, on the strategies of a plugin file: each of their
    declared horizons runs a short trial on a tiny surface."""
    names = load_plugin(plugin_file)
    assert names == ("contract_plugin_high", "contract_plugin_rows")
    assert load_plugin(plugin_file) == names  # a second load imports nothing twice
    for strategy in names:
        for h in REGISTRY[strategy].horizons:
            out = tmp_path / f"{strategy}_{h}.parquet"
            assert_meets_the_contract(strategy, h, make_surface(7), cheap_fit, out)


def test_the_contract_can_fail(
    plugin_file: Path, make_surface: Callable[..., Surface], cheap_fit: FitSettings, tmp_path: Path
) -> None:
    """A strategy whose path depends on how many were built before (not on the seed)
    breaks the contract: the same seed gives another trace."""
    load_plugin(plugin_file)

    @register("contract_plugin_bad", horizons=("1",))
    class Drifting:
        """Every cell in index order, from one cell further on each time it is built."""

        science_driven = False
        built = 0

        def __init__(self, grid: Grid, horizon: int | None) -> None:
            Drifting.built += 1
            self.path = [(c + Drifting.built) % grid.size for c in range(grid.size)]

        def next_cell(self, view: StepView) -> int | None:
            return next((c for c in self.path if not view.visited[c]), None)

    with pytest.raises(AssertionError):
        assert_meets_the_contract(
            "contract_plugin_bad", "1", make_surface(7), cheap_fit, tmp_path / "t.parquet"
        )


@pytest.mark.parametrize("h", REGISTRY["gpal"].horizons)
def test_gpal_steps_one_cell_at_every_horizon(
    make_surface: Callable[..., Surface], cheap_fit: FitSettings, h: str
) -> None:
    """gpal's own rule: every move one king step, unless boxed in (then nearest)."""
    surface = make_surface(7)
    trace = run_trial(surface, TrialConfig("tiny", "gpal", h, seed=1, n0=5, fit=cheap_fit))
    _check_moves(trace, surface.grid, parse_horizon("gpal", h), jump=False)


@pytest.mark.parametrize("h", REGISTRY["gpal_jump"].horizons)
def test_gpal_jump_lands_inside_its_horizon_at_every_horizon(
    make_surface: Callable[..., Surface], cheap_fit: FitSettings, h: str
) -> None:
    """gpal_jump's own rule: inside the horizon while it has a free cell, else nearest."""
    surface = make_surface(7)
    trace = run_trial(surface, TrialConfig("tiny", "gpal_jump", h, seed=1, n0=5, fit=cheap_fit))
    _check_moves(trace, surface.grid, parse_horizon("gpal_jump", h), jump=True)


def test_gpal_moves_one_step_on_a_long_run(
    make_surface: Callable[..., Surface], cheap_fit: FitSettings
) -> None:
    """A whole-grid gpal run: every move is one king step unless boxed in."""
    surface = make_surface(5)
    config = TrialConfig("tiny", "gpal", "global", seed=2, n0=3, budget_fraction=1.0, fit=cheap_fit)
    trace = run_trial(surface, config)
    assert sorted(trace["cell"]) == list(range(25))
    assert _check_moves(trace, surface.grid, None, jump=False) >= 1  # boxed in at least once


def test_gpal_jump_horizon_one_exhausts_and_falls_back(
    make_surface: Callable[..., Surface], cheap_fit: FitSettings
) -> None:
    """Covering the whole grid with h = 1 must hit an empty horizon (D6) and not hang."""
    surface = make_surface(5)
    config = TrialConfig("tiny", "gpal_jump", "1", seed=2, n0=3, budget_fraction=1.0, fit=cheap_fit)
    trace = run_trial(surface, config)
    assert sorted(trace["cell"]) == list(range(25))
    assert _check_moves(trace, surface.grid, 1, jump=True) >= 1


def readme_plugin(tmp_path: Path, name: str) -> Path:
    """The plugin file the README shows as ``workflow/strategies/<name>``, written out."""
    readme = (REPO / "README.md").read_text()
    block = readme.split(f"`workflow/strategies/{name}`\n```python\n", 1)[1].split("```", 1)[0]
    path = tmp_path / name
    path.write_text(block)
    return path


def test_the_readmes_random_walk_meets_the_contract_and_follows_the_seed(
    tmp_path: Path, make_surface: Callable[..., Surface], cheap_fit: FitSettings
) -> None:
    """The README's random walk, as printed: the contract holds (so another seed takes
    another path), the same seed gives the same path, and its draws leave the trial's
    other streams alone (its noise is the same as a strategy's that draws nothing)."""
    from gpal.strategies.plugins import unload_plugin

    path = readme_plugin(tmp_path, "random_walk.py")
    try:
        assert load_plugin(path) == ("random_walk",)
        surface = make_surface(7)
        assert_meets_the_contract("random_walk", "1", surface, cheap_fit, tmp_path / "t.parquet")
        config = TrialConfig("tiny", "random_walk", "1", seed=1, n0=5, fit=cheap_fit)
        first, other = run_trial(surface, config), run_trial(surface, replace(config, seed=2))
        assert first.cell.tolist() != other.cell.tolist()
        blind = run_trial(surface, replace(config, strategy="spiral", horizon="1"))
        noise = dict(zip(blind.cell, blind.y_obs, strict=True))
        shared = [(noise[c], y) for c, y in zip(first.cell, first.y_obs, strict=True) if c in noise]
        assert shared and all(theirs == ours for theirs, ours in shared)
    finally:
        unload_plugin(path)


#: Plugin strategies that break the rules, one way each.
FAULTY_PLUGIN = """
import time

import numpy as np

from gpal.strategies import JumpToTarget, StepView, register


class Faulty:
    science_driven = False

    def __init__(self, grid, horizon):
        self.size = grid.size


@register("faulty_raises", horizons=("1",))
class Raises(Faulty):
    def next_cell(self, view: StepView):
        if view.visited.sum() >= 3:
            raise KeyError("no such cell")
        return int(np.flatnonzero(~view.visited)[0])


@register("faulty_visited", horizons=("1",))
class Visited(Faulty):
    def next_cell(self, view: StepView):
        return 0


@register("faulty_outside", horizons=("1",))
class Outside(Faulty):
    def next_cell(self, view: StepView):
        return self.size


@register("faulty_negative", horizons=("1",))
class Negative(Faulty):
    def next_cell(self, view: StepView):
        return -1


@register("faulty_float", horizons=("1",))
class Float(Faulty):
    def next_cell(self, view: StepView):
        return 3.0


@register("faulty_slow", horizons=("1",))
class Slow(Faulty):
    def next_cell(self, view: StepView):
        while True:  # never returns, and swallows every Exception on its way
            try:
                time.sleep(1)
            except Exception:
                pass


@register("faulty_nan_scores", horizons=("1",))
class NanScores(JumpToTarget):
    def score(self, view: StepView, cells):
        return np.full(cells.size, np.nan)


@register("faulty_score_raises", horizons=("1",))
class ScoreRaises(JumpToTarget):
    def score(self, view: StepView, cells):
        return view.mean[cells] * self.weights[cells]  # never set: AttributeError


@register("slow_start", horizons=("1",))
class SlowStart(Faulty):
    def next_cell(self, view: StepView):
        if not view.visited.any():
            time.sleep(0.5)  # its first decision only: longer than a small limit
        free = np.flatnonzero(~view.visited)
        return int(free[0]) if free.size else None
"""


#: Each rule-breaking strategy of :data:`FAULTY_PLUGIN` and what its one line says, in
#: the trial of the tests below (the 7 x 7 surface, seed 1, n0 5, the cheap fit).
FAULTS = {
    "faulty_raises": r"raised KeyError: 'no such cell' at step 3, line 20 of .*faulty\.py",
    "faulty_score_raises": (
        r"raised AttributeError: 'ScoreRaises' object has no attribute 'weights' at step 5, "
        r"line 67 of .*faulty\.py"
    ),
    "faulty_visited": r"at step 1 returned cell 0, which is visited",
    "faulty_outside": r"at step 0 returned cell 49, outside the grid's cells 0\.\.48",
    "faulty_negative": r"at step 0 returned cell -1, outside the grid's cells",
    "faulty_float": r"at step 0 returned 3\.0 \(float\), not a cell index",
    "faulty_nan_scores": r"raised StrategyError: score returned NaN for \d+ of \d+ cells",
}


@pytest.fixture
def faulty_plugin(tmp_path: Path) -> Iterator[Path]:
    """:data:`FAULTY_PLUGIN` as ``tmp_path/faulty.py``; whatever loads it (the test, or
    `gpal trial --plugin` in this process) is unloaded afterwards."""
    from gpal.strategies.plugins import unload_plugin

    path = tmp_path / "faulty.py"
    path.write_text(FAULTY_PLUGIN)
    try:
        yield path
    finally:
        unload_plugin(path)


@pytest.mark.parametrize(("strategy", "message"), FAULTS.items())
def test_a_plugin_that_breaks_the_rules_is_named_in_one_line(
    faulty_plugin: Path, make_surface: Callable[..., Surface], cheap_fit: FitSettings,
    strategy: str, message: str,
) -> None:  # fmt: skip
    """An exception in a plugin's next_cell or score, or a choice that is no unvisited
    cell of the grid, stops the trial with one line naming the strategy, its file, the
    step and the value (negative cells would otherwise wrap around)."""
    from gpal.trial.simulate import StrategyFaultError

    load_plugin(faulty_plugin)
    config = TrialConfig("tiny", strategy, "1", seed=1, n0=5, fit=cheap_fit)
    with pytest.raises(StrategyFaultError, match=message) as failure:
        run_trial(make_surface(7), config)
    assert "\n" not in str(failure.value) and f"plugin file {faulty_plugin}" in str(failure.value)


def test_a_plugin_that_never_chooses_is_stopped_by_the_step_time_limit(
    faulty_plugin: Path, make_surface: Callable[..., Surface], cheap_fit: FitSettings
) -> None:
    """A plugin whose next_cell never returns (and catches every Exception) is stopped
    after ``step_seconds`` with one line naming it, the step and the limit."""
    from gpal.trial.simulate import StrategyFaultError

    load_plugin(faulty_plugin)
    config = TrialConfig("tiny", "faulty_slow", "1", seed=1, n0=5, fit=cheap_fit)
    started = time.monotonic()
    with pytest.raises(StrategyFaultError) as failure:
        run_trial(make_surface(7), config, step_seconds=0.3)
    assert time.monotonic() - started < 10
    message = str(failure.value)
    assert "\n" not in message and f"plugin file {faulty_plugin}" in message
    assert "took more than 0.3 s to choose a cell at step 0" in message


@pytest.mark.parametrize("seconds", [math.nan, math.inf, 1e10, -1.0])
def test_a_step_limit_outside_0_to_a_day_is_refused_before_the_trial(
    faulty_plugin: Path, make_surface: Callable[..., Surface], cheap_fit: FitSettings,
    seconds: float,
) -> None:  # fmt: skip
    """A limit that is no number of seconds in [0, a day] is one line naming it, before
    the trial: not a fault blamed on the plugin once its step starts (NaN, infinity, a
    limit beyond what the timer holds), nor no limit at all (a negative one)."""
    load_plugin(faulty_plugin)
    config = TrialConfig("tiny", "slow_start", "1", seed=1, n0=5, fit=cheap_fit)
    value = re.escape(f"{seconds:g}")
    message = rf"^step_seconds {value} is not a number of seconds in \[0, 86400\]: give e\.g\. 60"
    with pytest.raises(StrategyError, match=message + ", or 0 for no limit$"):
        run_trial(make_surface(7), config, step_seconds=seconds)


#: Where the `gpal trial` runs of the faulty plugin write, relative to its folder: below
#: ``results/``, which the runs find empty.
TRIAL_OUT = Path("results") / "traces" / "trace.parquet"
#: A progress line of `gpal trial` (one per tenth of the budget), which may come before
#: its error line.
PROGRESS_LINE = re.compile(r"\S+: \d+/\d+ samples \(\d+%\), [0-9.]+ s(, fit mode \w+)?")

#: How a test runs `gpal`: :func:`gpal_in_process` or :func:`run_gpal`, and what the
#: :func:`faulty_trial` fixture gives.
Runner = Callable[..., subprocess.CompletedProcess[str]]


@pytest.fixture
def faulty_trial(
    faulty_plugin: Path, make_surface: Callable[..., Surface], cheap_fit: FitSettings
) -> Runner:
    """``faulty_trial(strategy, *flags, runner=gpal_in_process)``: `gpal trial --plugin`
    of a strategy of the faulty plugin, the trial of the tests above from a surface file,
    in the plugin's folder, writing :data:`TRIAL_OUT`; ``runner`` is
    :func:`gpal_in_process` or :func:`run_gpal` (the real command)."""
    folder = faulty_plugin.parent
    write_surface(make_surface(7), folder / "tiny.parquet")
    (folder / "results").mkdir()
    fit = {"mode": cheap_fit.mode, "iterations": cheap_fit.iterations}

    def run(strategy: str, *flags: str, runner: Runner = gpal_in_process):
        return runner(
            "trial", "--plugin", str(faulty_plugin),
            "--surface", "tiny", "--surface-file", str(folder / "tiny.parquet"),
            "--strategy", strategy, "--horizon", "1", "--seed", "1",
            "--settings-json", json.dumps({"n0": 5, "fit": fit}),
            *flags, "--out", str(TRIAL_OUT), cwd=folder,
        )  # fmt: skip

    return run


@pytest.mark.parametrize(
    ("strategy", "flags", "message", "runner"),
    [
        *(
            pytest.param(name, (), message, gpal_in_process, id=name)
            for name, message in FAULTS.items()
            if name != "faulty_negative"
        ),
        pytest.param(
            "faulty_negative", (), FAULTS["faulty_negative"], run_gpal, id="faulty_negative-command"
        ),
        pytest.param(
            "slow_start",
            ("--step-seconds", "0.2"),
            r"took more than 0\.2 s to choose a cell at step 0: fix",
            gpal_in_process,
            id="slow_start-step-seconds",
        ),
    ],
)
def test_gpal_trial_of_a_faulty_plugin_exits_2_with_one_line_and_writes_nothing(
    faulty_trial: Runner, faulty_plugin: Path,
    strategy: str, flags: tuple[str, ...], message: str, runner: Runner,
) -> None:  # fmt: skip
    """Through `gpal trial` (in this process, and once as the real command): exit status
    2, one error line naming the strategy, its plugin file, the step and the value (after
    any progress lines, without a traceback), and nothing under ``results/``: no trace,
    no temporary file, not even the trace's folder. A plugin slower than
    ``--step-seconds`` is stopped the same way."""
    result = faulty_trial(strategy, *flags, runner=runner)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if not PROGRESS_LINE.fullmatch(line)]
    assert len(errors) == 1, result.stderr
    named = rf"gpal: error: strategy {strategy} \(plugin file {re.escape(str(faulty_plugin))}\) "
    assert re.match(named, errors[0]) and re.search(message, errors[0]), errors[0]
    assert list((faulty_plugin.parent / "results").iterdir()) == []


def test_gpal_trial_step_seconds_0_lifts_the_limit(
    faulty_trial: Runner, faulty_plugin: Path
) -> None:
    """The plugin that `--step-seconds 0.2` stops (half a second on its first decision)
    runs its whole trial with `--step-seconds 0`, no limit."""
    result = faulty_trial("slow_start", "--step-seconds", "0")
    assert result.returncode == 0, result.stderr
    trace = pd.read_parquet(faulty_plugin.parent / TRIAL_OUT)
    assert trace.cell.tolist() == list(range(25))  # the budget: half of the 49 cells


# --- the workflow's own plugin files ---------------------------------------------------

REPO = Path(__file__).resolve().parents[1]


def workflow_plugins(root: Path = REPO) -> list[Path]:
    """Every plugin file of a workflow: each ``.py`` file under ``workflow/strategies/``
    and each file a rule passes with ``strategy_plugin("...")`` (README "Adding a
    strategy"), so that adding a strategy adds its contract cases with no test edited."""
    files = set((root / "workflow" / "strategies").glob("*.py"))
    for rule in (root / "workflow" / "rules").rglob("*.smk"):
        named = re.findall(r"strategy_plugin\(\s*[\"']([^\"']+)[\"']", rule.read_text())
        files |= {root / name for name in named}
    return sorted(files)


@pytest.mark.parametrize(
    "path",
    workflow_plugins()
    or [pytest.param(None, marks=pytest.mark.skip(reason="the workflow has no plugin file"))],
)
def test_every_plugin_file_of_the_workflow_meets_the_contract(
    path: Path, make_surface: Callable[..., Surface], cheap_fit: FitSettings, tmp_path: Path
) -> None:
    """The contract on every strategy of every plugin file the workflow has, at each
    horizon it declares (skipped while it has none)."""
    from gpal.strategies.plugins import unload_plugin

    try:
        names = load_plugin(path)
        assert names, f"{path} registers no strategy"
        for strategy in names:
            for h in REGISTRY[strategy].horizons:
                out = tmp_path / f"{strategy}_{h}.parquet"
                assert_meets_the_contract(strategy, h, make_surface(7), cheap_fit, out)
    finally:
        unload_plugin(path)


def test_the_readmes_toy_strategy_is_found_where_the_readme_puts_it(tmp_path: Path) -> None:
    """A plugin under workflow/strategies/ and one a rule file names elsewhere are both
    contract cases."""
    (tmp_path / "workflow" / "strategies").mkdir(parents=True)
    (tmp_path / "workflow" / "rules" / "strategies").mkdir(parents=True)
    (tmp_path / "workflow" / "strategies" / "toy.py").write_text("")
    (tmp_path / "workflow" / "rules" / "strategies" / "other.smk").write_text(
        'params:\n    plugin=strategy_plugin("plugins/other.py"),\n'
    )
    assert workflow_plugins(tmp_path) == [
        tmp_path / "plugins" / "other.py",
        tmp_path / "workflow" / "strategies" / "toy.py",
    ]


# --- gpal_disk: the seed paper's scripts' NN / local rule (D7) ------------------------


def _disk_view(position: int, visited: list[int], variance: np.ndarray) -> StepView:
    grid = _grid(13, 13)
    mask = np.zeros(grid.size, bool)
    mask[visited] = True
    return StepView(grid, position, mask, 3, np.zeros(grid.size), variance)


def test_gpal_disk_scores_every_cell_of_its_3_sqrt3_disk_visited_ones_included() -> None:
    strategy = REGISTRY["gpal_disk"].factory(_grid(13, 13), 3)
    centre = 6 * 13 + 6
    view = _disk_view(centre, [centre], np.zeros(169))
    cells = strategy.candidates(view)
    # di^2 + dj^2 <= 27: (5, 1) is inside (26), (5, 2) (29) and (4, 4) (32) are not
    offsets = {(int(c) // 13 - 6, int(c) % 13 - 6) for c in cells}
    assert (5, 1) in offsets and (4, 3) in offsets and (0, 0) in offsets
    assert (5, 2) not in offsets and (4, 4) not in offsets and (6, 0) not in offsets
    assert len(cells) == 89  # 11 + 2 x (11 + 9 + 9 + 7 + 3), row by row
    # a visited cell can be the target: the scripts argmax their whole disk
    variance = np.zeros(169)
    variance[centre + 1] = 1.0
    view = _disk_view(centre, [centre, centre + 1], variance)
    assert strategy.target(view) == centre + 1


def test_gpal_disk_steps_toward_its_target_or_to_the_disks_cell_nearest_that_step() -> None:
    strategy = REGISTRY["gpal_disk"].factory(_grid(13, 13), 3)
    centre = 6 * 13 + 6
    variance = np.zeros(169)
    target = centre + 5  # (6, 11): five cells along x2, inside the disk
    variance[target] = 1.0
    assert strategy.next_cell(_disk_view(centre, [centre], variance)) == centre + 1
    # that neighbour visited: the disk's unvisited cell nearest to it (ties: lowest index)
    after = strategy.next_cell(_disk_view(centre, [centre, centre + 1], variance))
    assert after == centre + 1 - 13  # (5, 7), at 1 dx from (6, 7), before (6, 8) and (7, 7)
