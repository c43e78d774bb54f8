"""What a strategy sees, what it must provide, and the registry of strategies by name.

A strategy decides the rover's next cell from a :class:`StepView`: the grid, where the
rover is, which cells are visited, and (for science-driven strategies) the posterior
mean and variance at every cell. It never sees storage, files or the workflow.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from gpal.data.grid import Grid

Horizon = int | None  # cells (Chebyshev half-width); None = global


class StrategyError(ValueError):
    """Unknown strategy or a horizon it does not accept; the message lists what is allowed."""


@dataclass(frozen=True)
class StepView:
    """The rover's state at a decision point.

    ``position`` is the rover's cell, None before its first sample (the first decision
    of a science-blind strategy, which chooses its start). ``rng`` is the trial's own
    generator for the strategy's random choices: one per trial, drawn on from decision
    to decision, derived from (base seed, surface, seed, strategy name) and independent
    of the start cell, walk and noise streams, so a random strategy is reproducible and
    a strategy that never draws leaves every other draw as it was (None outside a
    trial)."""

    grid: Grid
    position: int | None
    visited: np.ndarray  # (N,) bool
    horizon: Horizon
    mean: np.ndarray | None = None  # (N,) posterior mean, None before the first fit
    variance: np.ndarray | None = None  # (N,) latent posterior variance
    rng: np.random.Generator | None = None

    @property
    def here(self) -> int:
        """The rover's cell; a :class:`StrategyError` before its first sample."""
        if self.position is None:
            raise StrategyError(
                "the rover has no position before its first sample: choose a start cell "
                "when view.position is None"
            )
        return self.position

    def within_horizon(self) -> np.ndarray:
        """Cells inside the horizon square around the rover (all cells if global)."""
        return self.grid.within(self.here, self.horizon)

    def unvisited(self, cells: np.ndarray) -> np.ndarray:
        return cells[~self.visited[cells]]

    def nearest_unvisited(self, toward: int | None = None) -> int | None:
        """The unvisited cell nearest the rover; ties go to the cell nearest ``toward``,
        then to the lowest index. None if every cell is visited."""
        candidates = np.flatnonzero(~self.visited)
        if candidates.size == 0:
            return None
        dist = np.round(self.grid.distances_from(self.here)[candidates], 9)
        tie = (
            np.round(self.grid.distances_from(toward)[candidates], 9)
            if toward is not None
            else np.zeros(candidates.size)
        )
        order = np.lexsort((candidates, tie, dist))
        return int(candidates[order[0]])


class Strategy(Protocol):
    """The contract every strategy meets.

    ``science_driven`` strategies receive the posterior in their view and start with
    the initial random walk; science-blind ones follow a fixed path from ``start``.
    """

    name: ClassVar[str]
    science_driven: ClassVar[bool]

    def next_cell(self, view: StepView) -> int | None:
        """The next cell to sample, or None when the strategy has nothing left to do."""
        ...


@dataclass(frozen=True)
class StrategyInfo:
    """A registered strategy: how to build it and the horizons it declares.

    The declared horizons are the only ones it runs with: :func:`parse_horizon` (hence
    ``gpal trial``) and the workflow's config check refuse any other."""

    name: str
    factory: Callable[[Grid, Horizon], Strategy]
    horizons: tuple[str, ...]  # canonical texts: "1", "10", "global"

    @property
    def allows_global(self) -> bool:
        """Whether ``global`` (every cell) is among the declared horizons."""
        return "global" in self.horizons


REGISTRY: dict[str, StrategyInfo] = {}

#: A horizon as text: digits without sign, spaces or leading zeros (trace paths use it).
CANONICAL_HORIZON = re.compile(r"[1-9][0-9]*")


def register(name: str, horizons: Sequence[str]) -> Callable[[type], type]:
    """Class decorator: add a strategy under ``name`` with the horizons it runs with
    (canonical texts, e.g. ``("1", "3", "global")``); duplicates and malformed or
    repeated horizons are refused."""
    declared = tuple(str(h) for h in horizons)
    malformed = [h for h in declared if h != "global" and not CANONICAL_HORIZON.fullmatch(h)]
    if not declared or malformed or len(set(declared)) != len(declared):
        raise StrategyError(
            f"strategy {name!r} declares horizons {list(declared)}: declare at least one, each "
            "once, as digits without sign or leading zeros, or 'global'"
        )

    def decorate(cls: type) -> type:
        if name in REGISTRY:
            raise StrategyError(f"strategy {name!r} is registered twice; pick another name")
        cls.name = name
        REGISTRY[name] = StrategyInfo(name, cls, declared)
        return cls

    return decorate


def declared_horizons(strategy: str) -> str:
    """The horizons a strategy declares, for messages: '1, 3, global'."""
    return ", ".join(get_info(strategy).horizons)


def parse_horizon(strategy: str, text: str | int) -> Horizon:
    """Validate a horizon for a strategy: one it declares, a positive integer of cells or
    ``global``.

    Only the canonical spelling is accepted ("3", not "03", "+3" or " 3"): the horizon
    names trace files and database keys, so two spellings would be two trials."""
    info = get_info(strategy)
    kinds = ["a positive integer"] if info.horizons != ("global",) else []
    kinds += ["'global'"] if info.allows_global else []
    allowed = f"{' or '.join(kinds)} (declared: {declared_horizons(strategy)})"
    text = str(text)
    if text == "global" and not info.allows_global:
        raise StrategyError(f"horizon 'global' is not valid for {strategy}: use {allowed}")
    if text == "global" or CANONICAL_HORIZON.fullmatch(text):
        if text not in info.horizons:
            raise StrategyError(
                f"horizon {text} is not a horizon of {strategy}: use one of its declared "
                f"horizons {declared_horizons(strategy)}"
            )
        return None if text == "global" else int(text)
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is not None and value < 1:
        raise StrategyError(f"horizon {value} is not valid for {strategy}: use {allowed}")
    raise StrategyError(
        f"horizon {text!r} is not valid for {strategy}: use {allowed}, written as digits "
        "without sign, spaces or leading zeros"
    )


def declared_configs(*strategies: str) -> tuple[tuple[str, str], ...]:
    """Every (strategy, horizon) the given strategies declare, in the order given and
    declared: the configurations the reports' claims are about."""
    return tuple((name, h) for name in strategies for h in get_info(name).horizons)


def get_info(strategy: str) -> StrategyInfo:
    if strategy not in REGISTRY:
        raise StrategyError(
            f"unknown strategy {strategy!r}: use one of {', '.join(sorted(REGISTRY))}"
        )
    return REGISTRY[strategy]


def make_strategy(strategy: str, grid: Grid, horizon: Horizon) -> Strategy:
    return get_info(strategy).factory(grid, horizon)
