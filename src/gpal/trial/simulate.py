"""One trial: initial random walk, then ask the strategy, move, sample, update the GP.

The loop follows docs/algorithm.md "One trial": budget ``n_max = ceil(fraction * N)``
(or a fixed number of samples, ``budget_samples``), no cell sampled twice, Euclidean
distances, the first model fitted at ``n0`` samples, and one trace row per sample with
every per-row quantity.
"""

from __future__ import annotations

import copy
import math
import numbers
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from gpal.config.settings import SettingsError, check_trial_settings, sample_budget, walk_problem
from gpal.data.surfaces import Surface
from gpal.gp.learner import FitRecord, Learner
from gpal.gp.posterior import GridPosterior
from gpal.gp.schedule import FitSettings, precision_problem
from gpal.stopping import TruthFreeTrace, make_rule
from gpal.strategies import StepView, Strategy, make_strategy, parse_horizon
from gpal.strategies.plugins import STEP_SECONDS, check_step_seconds, plugin_file
from gpal.trial.seeding import stream
from gpal.trial.signals import SignalTracker

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class ModelStep:
    """What an observer of a trial sees after each model update (it must not steer).

    ``choose(posterior)`` is the cell the strategy would pick next from ``posterior``:
    the trial's own choice for ``self.posterior``, a counterfactual for another model.
    """

    n: int
    cells: tuple[int, ...]
    y: np.ndarray
    posterior: GridPosterior
    record: FitRecord
    choose: Callable[[GridPosterior], int | None]


Observer = Callable[[ModelStep], None]


class TrialConfigError(ValueError):
    """An invalid trial setting; the message names the setting and the allowed values."""


@dataclass(frozen=True)
class TrialConfig:
    """Everything that defines one trial besides the surface's data."""

    surface: str
    strategy: str
    horizon: str
    seed: int
    base_seed: int = 0
    n0: int = 10
    budget_fraction: float = 0.5
    budget_samples: int | None = None  # a fixed budget; budget_fraction is then unused
    variance_stop: float | None = None
    fit: FitSettings = field(default_factory=FitSettings)
    #: A stopping rule that may end the trial early (None: the budget ends it), and the
    #: parameters of the rules by name (``stopping.rules`` of the config).
    stop: str | None = None
    stopping: dict[str, dict[str, object]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "horizon", str(self.horizon))  # "3" and 3 are one horizon
        parse_horizon(self.strategy, self.horizon)
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral):
            raise TrialConfigError(f"seed {self.seed!r} is not an integer: fix the trial settings")
        if self.seed < 0:
            raise TrialConfigError(f"seed {self.seed} is negative: use an integer >= 0")
        if self.seed >= 2**63:
            raise TrialConfigError(
                f"seed {self.seed} does not fit the trace's 64-bit seed column: use a seed < 2^63"
            )
        try:  # the config's own schema, so that a setting is checked by one definition
            check_trial_settings(self._schema_settings(), prefix="trial settings")
        except SettingsError as err:
            raise TrialConfigError(str(err)) from None
        problem = precision_problem(self.fit.mode, self.fit.precision)
        if problem:
            raise TrialConfigError(problem)
        if self.stop is not None:
            make_rule(self.stop, self.stopping)  # a rule its parameters cannot build: one line

    def _schema_settings(self) -> dict[str, object]:
        """The settings the config schema checks, in the form of its ``trial`` section
        plus the budget. The stopping rule is not among them: :func:`make_rule` checks its
        name and parameters, in messages that name the rule."""
        settings: dict[str, object] = {
            "base_seed": self.base_seed,
            "n0": self.n0,
            "budget_fraction": self.budget_fraction,
            "variance_stop": self.variance_stop,
            "fit": asdict(self.fit),
        }
        if self.budget_samples is not None:
            settings["budget_samples"] = self.budget_samples
        return settings

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def budget(config: TrialConfig, n_valid: int) -> int:
    """n_max of this trial on a surface of ``n_valid`` cells (:func:`sample_budget`)."""
    return sample_budget(config.budget_fraction, config.budget_samples, n_valid)


def budget_rule(config: TrialConfig, n_valid: int) -> str:
    """How the budget came about, for messages: '441 cells x budget_fraction 0.5'."""
    if config.budget_samples is not None:
        return f"budget_samples {config.budget_samples}"
    return f"{n_valid} cells x budget_fraction {config.budget_fraction}"


class _Rover:
    """Position, visited set and odometry of one rover on one surface."""

    def __init__(self, surface: Surface) -> None:
        self.grid = surface.grid
        self.visited = ~np.isfinite(surface.truth)  # invalid cells are never sampled
        self.cells: list[int] = []
        self.distance_cum = 0.0
        self.distance_3d_cum = 0.0
        self.elevation = surface.elevation

    @property
    def position(self) -> int | None:
        return self.cells[-1] if self.cells else None

    def view(
        self, horizon: int | None, posterior: GridPosterior | None, rng: np.random.Generator
    ) -> StepView:
        return StepView(
            grid=self.grid,
            position=self.position,
            visited=self.visited,
            horizon=horizon,
            mean=posterior.mean if posterior is not None else None,
            variance=posterior.variance if posterior is not None else None,
            rng=rng,
        )

    def move_to(self, cell: int) -> float:
        if self.visited[cell]:
            raise RuntimeError(f"cell {cell} chosen twice; a strategy must pick unvisited cells")
        step = 0.0
        if self.cells:
            step = self.grid.distance(self.cells[-1], cell)
            if self.elevation is not None:
                dz = self.elevation[cell] - self.elevation[self.cells[-1]]
                self.distance_3d_cum += math.hypot(step, dz)
        self.distance_cum += step
        self.cells.append(int(cell))
        self.visited[cell] = True
        return step

    def random_walk_step(self, rng: np.random.Generator) -> int:
        """A uniformly chosen unvisited 8-neighbour, else the nearest unvisited cell."""
        assert self.position is not None
        free = self.grid.neighbours(self.position)
        free = free[~self.visited[free]]
        if free.size:
            return int(rng.choice(free))
        nearest = self.view(1, None).nearest_unvisited()
        assert nearest is not None
        return nearest


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2))) if a.size else float("nan")


def _model_columns(
    surface: Surface,
    observed: np.ndarray,
    rover: _Rover,
    horizon: int | None,
    posterior: GridPosterior,
    record: FitRecord,
) -> dict[str, object]:
    """Every model-derived quantity of one trace row."""
    valid = np.isfinite(surface.truth)
    mean, var = posterior.mean, posterior.variance
    local = surface.grid.within(rover.position, horizon)  # type: ignore[arg-type]
    local = local[valid[local]]
    unvisited = valid & ~rover.visited
    hp = record.hyperparameters
    pred_argmin = int(np.argmin(np.where(valid, mean, np.inf)))  # the model's minimum cell
    return {
        "rmse_true": _rmse(mean[valid], surface.truth[valid]),
        "rmse_obs": _rmse(mean[valid], observed[valid]),
        "rmse_local": _rmse(mean[local], surface.truth[local]),
        "rmse_unvisited": _rmse(mean[unvisited], surface.truth[unvisited]),
        "var_mean": float(np.mean(var[valid])),
        "var_max": float(np.max(var[valid])),
        "var_mean_local": float(np.mean(var[local])),
        "var_max_local": float(np.max(var[local])),
        "loo_rmse": float(np.sqrt(np.mean(posterior.loo_residuals() ** 2))),
        "constant": hp.constant,
        "noise": hp.noise,
        "outputscale": hp.outputscale,
        "lengthscale1": hp.lengthscale1,
        "lengthscale2": hp.lengthscale2,
        "nll": record.nll,
        "jitter": record.jitter,
        "refit": record.refit,
        "pred_argmin_cell": pred_argmin,
        "pred_argmin_x1": float(surface.grid.coords[pred_argmin, 0]),
        "pred_argmin_x2": float(surface.grid.coords[pred_argmin, 1]),
        "fit_seconds": record.seconds,
    }


class StrategyFaultError(TrialConfigError):
    """A strategy raised, or chose no valid cell; one line naming it, the step and why."""


def _origin(strategy: object) -> str:
    """Where a strategy is defined, for messages: its plugin file, or gpal's module."""
    path = plugin_file(type(strategy).__module__)
    return f"plugin file {path}" if path is not None else f"module {type(strategy).__module__}"


class _StepTimeout(BaseException):
    """Raised inside a plugin that overran its step (a BaseException, so that the
    plugin's own ``except Exception`` cannot swallow it)."""


@contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    """Interrupt the block after ``seconds`` of wall time (SIGALRM; not at all off the
    main thread, where signals cannot be set, or with ``seconds`` <= 0)."""
    if seconds <= 0 or threading.current_thread() is not threading.main_thread():
        yield
        return

    def overrun(signum: int, frame: object) -> None:
        raise _StepTimeout

    previous = signal.signal(signal.SIGALRM, overrun)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def decide(
    strategy: Strategy, view: StepView, step: int, step_seconds: float = STEP_SECONDS
) -> int | None:
    """The strategy's next cell, checked: an exception it raises in a plugin file, a
    plugin that takes more than ``step_seconds`` to choose, or a choice that is not an
    unvisited cell of the grid (visited, out of range, negative, not an integer), is a
    one-line :class:`StrategyFaultError` naming the strategy, its file and line, the
    step and the value. An exception of a built-in strategy is a gpal defect and keeps
    its traceback."""
    name = f"strategy {strategy.name} ({_origin(strategy)})"
    plugin = plugin_file(type(strategy).__module__) is not None
    try:
        with _time_limit(step_seconds if plugin else 0.0):
            cell = strategy.next_cell(view)
    except _StepTimeout:
        raise StrategyFaultError(
            f"{name} took more than {step_seconds:g} s to choose a cell at step {step}: fix "
            "the strategy (or raise plugin_step_seconds)"
        ) from None
    except Exception as err:
        if not plugin:
            raise
        frames = [f for f in traceback.extract_tb(err.__traceback__) if f.filename != __file__]
        line = f", line {frames[-1].lineno} of {frames[-1].filename}" if frames else ""
        reason = str(err).splitlines()[0] if str(err) else ""
        raise StrategyFaultError(
            f"{name} raised {type(err).__name__}{': ' + reason if reason else ''} at step "
            f"{step}{line}: fix the strategy"
        ) from None
    if cell is None:
        return None
    size = view.visited.size
    if isinstance(cell, bool) or not isinstance(cell, int | np.integer):
        problem = f"returned {cell!r} ({type(cell).__name__}), not a cell index (an int) or None"
    elif not 0 <= cell < size:
        problem = f"returned cell {cell}, outside the grid's cells 0..{size - 1}"
    elif view.visited[cell]:
        problem = f"returned cell {cell}, which is visited or invalid: return an unvisited cell"
    else:
        return int(cell)
    raise StrategyFaultError(f"{name} at step {step} {problem}")


def run_trial(
    surface: Surface,
    config: TrialConfig,
    progress: Progress | None = None,
    observer: Observer | None = None,
    step_seconds: float = STEP_SECONDS,
) -> pd.DataFrame:
    """Run one trial and return its trace, one row per sample (see ``trace_schema.TRACE_SCHEMA``).

    The trial ends when the budget is spent, the strategy has no cell left, the mean
    variance falls below ``variance_stop``, or the stopping rule ``config.stop`` fires on
    the truth-free columns of the rows so far; the last row's ``stop_reason`` says which.
    ``observer``, if given, is called after every model update (benchmarks use it to
    compare other fits on the same data); it cannot change the trial. A plugin strategy
    may take ``step_seconds`` to choose each cell (:func:`decide`).
    """
    check_step_seconds(step_seconds)
    if config.surface != surface.name:
        raise TrialConfigError(
            f"config is for surface {config.surface!r} but the surface is {surface.name!r}"
        )
    horizon = parse_horizon(config.strategy, config.horizon)
    strategy = make_strategy(config.strategy, surface.grid, horizon)
    observed = surface.observed(stream(config.base_seed, surface.name, config.seed, "noise"))
    walk_rng = stream(config.base_seed, surface.name, config.seed, "walk")
    # the strategy's own draws: by its name, so that they disturb no other stream
    strategy_rng = stream(
        config.base_seed, surface.name, config.seed, f"strategy:{config.strategy}"
    )
    n_valid = int(np.isfinite(surface.truth).sum())
    n_max = budget(config, n_valid)
    if n_max > n_valid:
        raise TrialConfigError(
            f"budget_samples {n_max} exceeds the {n_valid} cells of {surface.name} (a cell is "
            "never sampled twice): lower it"
        )
    walk = walk_problem(config.n0, n_max) if strategy.science_driven else None
    if walk:
        raise TrialConfigError(
            f"{walk} on {surface.name} ({budget_rule(config, n_valid)}): lower n0"
        )
    rover = _Rover(surface)
    learner = Learner(surface.grid.coords, n_max, config.fit)
    rows: list[dict[str, object]] = []
    posterior: GridPosterior | None = None
    signals = SignalTracker(np.isfinite(surface.truth))
    rule = make_rule(config.stop, config.stopping) if config.stop is not None else None
    stop_reason = "budget"

    while len(rover.cells) < n_max:
        started = time.perf_counter()
        n = len(rover.cells)
        in_walk = strategy.science_driven and n < config.n0
        if in_walk:
            if n == 0:
                cell = int(walk_rng.choice(np.flatnonzero(~rover.visited)))
            else:
                cell = rover.random_walk_step(walk_rng)
        else:
            view = rover.view(horizon, posterior, strategy_rng)
            chosen = decide(strategy, view, n, step_seconds)
            if chosen is None:
                stop_reason = "path_end"
                break
            cell = chosen
        step = rover.move_to(cell)
        row: dict[str, object] = {
            "step": n,
            "phase": "init" if n < config.n0 else "explore",
            "cell": cell,
            "x1": float(surface.grid.coords[cell, 0]),
            "x2": float(surface.grid.coords[cell, 1]),
            "y_obs": float(observed[cell]),
            "y_true": float(surface.truth[cell]),
            "distance": step,
            "distance_cum": rover.distance_cum,
            "distance_3d_cum": rover.distance_3d_cum if surface.elevation is not None else None,
        }
        if n + 1 >= config.n0:
            signals.before_update(posterior, cell, float(observed[cell]))
            record = learner.update(rover.cells, observed[rover.cells])
            posterior = learner.posterior
            assert posterior is not None
            row.update(_model_columns(surface, observed, rover, horizon, posterior, record))
            row.update(signals.after_update(posterior, record))
        row["step_seconds"] = time.perf_counter() - started  # without the observer's time
        rows.append(row)
        if observer is not None and n + 1 >= config.n0:
            assert posterior is not None
            observer(
                ModelStep(
                    n=n + 1,
                    cells=tuple(rover.cells),
                    y=observed[rover.cells],
                    posterior=posterior,
                    record=record,
                    # a copy of the strategy's generator: a hypothetical choice draws nothing
                    choose=lambda other: strategy.next_cell(
                        rover.view(horizon, other, copy.deepcopy(strategy_rng))
                    ),
                )
            )
        if progress is not None:
            progress(n + 1, n_max)
        if (
            posterior is not None
            and config.variance_stop is not None
            and float(np.mean(posterior.variance)) < config.variance_stop
        ):
            stop_reason = "variance_stop"
            break
        if rule is not None and posterior is not None:
            flags = rule.stop_flags(TruthFreeTrace.from_rows(rows, rule.needs))  # no truth
            if flags[-1]:
                stop_reason = f"rule:{config.stop}"
                break

    if rows:
        rows[-1]["stop_reason"] = stop_reason
    if posterior is None and rows:  # a path shorter than n0 fits one model at its end
        record = learner.update(rover.cells, observed[rover.cells])
        assert learner.posterior is not None
        rows[-1].update(
            _model_columns(surface, observed, rover, horizon, learner.posterior, record)
        )

    trace = pd.DataFrame(rows)
    final = learner.posterior
    if final is not None:  # the last model's map, for figures (stored as file metadata)
        trace.attrs["final_posterior"] = {
            "mean": final.mean.tolist(),
            "variance": final.variance.tolist(),
        }
    trace.insert(0, "surface", config.surface)
    trace.insert(1, "strategy", config.strategy)
    trace.insert(2, "horizon", config.horizon)
    trace.insert(3, "seed", config.seed)
    return trace
