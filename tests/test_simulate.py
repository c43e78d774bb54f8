"""The trial loop: initial walk, budget, first model, determinism, pairing, distances."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pandas as pd
import pytest

from gpal.data.surfaces import Surface
from gpal.gp.schedule import FitSettings
from gpal.stopping import StoppingError
from gpal.strategies import StrategyError
from gpal.traces.schema import TIMING_COLUMNS
from gpal.trial.seeding import stream
from gpal.trial.simulate import TrialConfig, TrialConfigError, budget, run_trial

Factory = Callable[..., Surface]


def _run(surface: Surface, strategy: str = "gpal", h: str = "1", seed: int = 0, **kw: object):
    kw.setdefault("n0", 5)
    kw.setdefault("fit", FitSettings(iterations=5))
    return run_trial(surface, TrialConfig(surface.name, strategy, h, seed, **kw))  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def surface7(make_surface: Factory) -> Surface:
    return make_surface(7)


@pytest.fixture(scope="module")
def gpal_trace(surface7: Surface) -> pd.DataFrame:
    return _run(surface7, "gpal", "1", seed=0)


def test_initial_walk_is_n0_king_moves(surface7: Surface, gpal_trace: pd.DataFrame) -> None:
    grid = surface7.grid
    assert gpal_trace["phase"].tolist() == ["init"] * 5 + ["explore"] * (len(gpal_trace) - 5)
    walk = gpal_trace["cell"].tolist()[:5]
    for k in range(1, 5):
        free = set(grid.neighbours(walk[k - 1]).tolist()) - set(walk[:k])
        assert free, "the walk was boxed in; pick another seed for this test"
        assert walk[k] in free


def test_budget_is_ceil_of_fraction_times_cells(surface7: Surface) -> None:
    assert len(_run(surface7, budget_fraction=0.5)) == 25  # ceil(24.5)
    assert len(_run(surface7, budget_fraction=0.3)) == 15  # ceil(14.7)
    assert len(_run(surface7, "gpal_jump", budget_fraction=0.2)) == 10  # ceil(9.8)


def test_budget_samples_fixes_the_budget_whatever_the_fraction(surface7: Surface) -> None:
    assert len(_run(surface7, "gpal_jump", budget_fraction=0.9, budget_samples=12)) == 12
    assert len(_run(surface7, "spiral", "1", budget_samples=7)) == 7
    config = TrialConfig("s", "gpal", "1", 0, budget_fraction=0.5, budget_samples=109)
    assert budget(config, 441) == 109


def test_budget_samples_beyond_the_cells_or_below_n0_is_refused(surface7: Surface) -> None:
    with pytest.raises(TrialConfigError, match="budget_samples 50 exceeds the 49 cells"):
        run_trial(surface7, TrialConfig("tiny", "gpal", "1", 0, budget_samples=50))
    with pytest.raises(TrialConfigError, match=r"n0 = 10 is not below .* \(budget_samples 8\)"):
        run_trial(surface7, TrialConfig("tiny", "gpal", "1", 0, budget_samples=8))


@pytest.mark.parametrize(
    ("fraction", "cells", "expected"),
    [
        (0.5, 441, 221),
        (0.5, 2601, 1301),
        (0.5, 169, 85),
        (0.25, 625, 157),
        (0.07, 100, 7),
        (0.1, 30, 3),
        (1.0, 49, 49),
        (0.3, 10, 3),
    ],
)
def test_budget_has_no_float_round_up(fraction: float, cells: int, expected: int) -> None:
    config = TrialConfig("s", "gpal", "1", 0, budget_fraction=fraction)
    assert budget(config, cells) == expected


def test_first_model_is_fitted_at_n0_samples(gpal_trace: pd.DataFrame) -> None:
    model_columns = ["rmse_true", "rmse_obs", "var_mean", "loo_rmse", "nll", "noise"]
    before, after = gpal_trace.iloc[:4], gpal_trace.iloc[4:]
    assert before[model_columns].isna().all().all()
    assert after[model_columns].notna().all().all()
    assert (after["rmse_true"] > 0).all()
    assert (after["var_max"] >= after["var_mean"]).all()


def test_blind_path_shorter_than_n0_fits_one_model_at_its_end(make_surface: Factory) -> None:
    surface = make_surface(11)  # boustrophedon h = 10 on 11 x 11: cells 0, 10, 120, 110
    trace = _run(surface, "boustrophedon", "10", n0=10)
    assert trace["cell"].tolist() == [0, 10, 120, 110]
    assert trace["rmse_true"].iloc[:3].isna().all()
    assert np.isfinite(trace["rmse_true"].iloc[3])
    assert np.isfinite(trace["loo_rmse"].iloc[3])
    assert (trace["phase"] == "init").all()


def test_distances_are_euclidean_steps(surface7: Surface, gpal_trace: pd.DataFrame) -> None:
    xy = gpal_trace[["x1", "x2"]].to_numpy()
    steps = np.r_[0.0, np.hypot(*np.diff(xy, axis=0).T)]
    np.testing.assert_allclose(gpal_trace["distance"], steps, atol=1e-12)
    np.testing.assert_allclose(gpal_trace["distance_cum"], np.cumsum(steps), atol=1e-12)
    dx = surface7.grid.dx
    assert set(np.round(gpal_trace["distance"].iloc[1:] / dx, 9)) <= {1.0, round(math.sqrt(2), 9)}


def test_rows_carry_truth_and_the_observed_field(
    surface7: Surface, gpal_trace: pd.DataFrame
) -> None:
    cells = gpal_trace["cell"].to_numpy()
    np.testing.assert_array_equal(gpal_trace["y_true"], surface7.truth[cells])
    field = surface7.observed(stream(0, "tiny", 0, "noise"))
    np.testing.assert_array_equal(gpal_trace["y_obs"], field[cells])
    assert not np.allclose(gpal_trace["y_obs"], gpal_trace["y_true"])
    assert (gpal_trace[["surface", "strategy", "horizon"]].iloc[0] == ["tiny", "gpal", "1"]).all()
    assert (gpal_trace["seed"] == 0).all()


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(
        a.drop(columns=list(TIMING_COLUMNS)), b.drop(columns=list(TIMING_COLUMNS))
    )


def test_same_config_gives_identical_traces(surface7: Surface, gpal_trace: pd.DataFrame) -> None:
    _same(_run(surface7, "gpal", "1", seed=0), gpal_trace)


def test_different_seeds_give_different_walks_and_noise(
    surface7: Surface, gpal_trace: pd.DataFrame
) -> None:
    other = _run(surface7, "gpal", "1", seed=1, budget_fraction=0.2)
    assert other["cell"].tolist()[:5] != gpal_trace["cell"].tolist()[:5]
    field0 = surface7.observed(stream(0, "tiny", 0, "noise"))
    field1 = surface7.observed(stream(0, "tiny", 1, "noise"))
    cells = other["cell"].to_numpy()
    np.testing.assert_array_equal(other["y_obs"], field1[cells])
    assert not np.allclose(field1[cells], field0[cells])


def test_strategies_share_start_walk_and_noise_for_a_seed(
    surface7: Surface, gpal_trace: pd.DataFrame
) -> None:
    jump = _run(surface7, "gpal_jump", "global", seed=0)
    assert jump["cell"].iloc[0] == gpal_trace["cell"].iloc[0]
    assert jump["cell"].tolist()[:5] == gpal_trace["cell"].tolist()[:5]  # same initial walk
    spiral = _run(surface7, "spiral", "1", seed=0, budget_fraction=0.2)
    noise = {}
    for trace in (gpal_trace, jump, spiral):
        for cell, y_obs, y_true in trace[["cell", "y_obs", "y_true"]].itertuples(index=False):
            noise.setdefault(cell, set()).add(y_obs - y_true)
    assert all(len(values) == 1 for values in noise.values())
    shared = set(spiral["cell"]) & set(gpal_trace["cell"])
    assert shared, "the spiral and the gpal walk should share at least one cell"


def test_blind_paths_start_at_a_fixed_cell(surface7: Surface) -> None:
    a = _run(surface7, "spiral", "2", seed=0)
    b = _run(surface7, "spiral", "2", seed=5)
    assert a["cell"].tolist() == b["cell"].tolist()
    assert not np.allclose(a["y_obs"], b["y_obs"])


def test_variance_stop_ends_the_trial_early(surface7: Surface) -> None:
    trace = _run(surface7, variance_stop=1e9)
    assert len(trace) == 5  # stops right after the first model


def test_noiseless_surface_observes_the_truth(make_surface: Factory) -> None:
    trace = _run(make_surface(5, noise="none"), budget_fraction=0.4)
    np.testing.assert_array_equal(trace["y_obs"], trace["y_true"])


@pytest.mark.parametrize(
    ("kwargs", "error", "text"),
    [
        ({"seed": -1}, TrialConfigError, "seed -1 is negative"),
        ({"budget_fraction": 0.0}, TrialConfigError, "budget_fraction: 0.0 is less than or equal"),
        ({"budget_fraction": 1.5}, TrialConfigError, "budget_fraction: 1.5 is greater than"),
        ({"n0": 0}, TrialConfigError, "n0: 0 is less than the minimum of 1"),
        ({"horizon": "0"}, StrategyError, "positive integer"),
        ({"strategy": "spiral", "horizon": "global"}, StrategyError, "positive integer"),
        ({"strategy": "zigzag"}, StrategyError, "unknown strategy"),
        ({"fit": FitSettings(mode="slow")}, TrialConfigError, "fit.mode: 'slow' is not one of"),
        ({"budget_fraction": "half"}, TrialConfigError, "budget_fraction: 'half' is not of type"),
        ({"n0": 2.5}, TrialConfigError, "n0: 2.5 is not of type 'integer'"),
        ({"budget_samples": 0}, TrialConfigError, "budget_samples: 0 is less than the minimum"),
        ({"budget_samples": 10.5}, TrialConfigError, "budget_samples: 10.5 is not of type"),
        ({"seed": "1"}, TrialConfigError, "seed '1' is not an integer"),
        ({"fit": FitSettings(iterations="5")}, TrialConfigError, "fit.iterations: '5' is not of"),  # type: ignore[arg-type]
        ({"variance_stop": -1.0}, TrialConfigError, "variance_stop: -1.0 is less than or equal"),
        ({"n0": True}, TrialConfigError, "n0: True is not of type 'integer'"),
        ({"n0": 10.0}, TrialConfigError, "n0: 10.0 is not of type 'integer'"),  # range(10.0)
        ({"budget_samples": 109.0}, TrialConfigError, "budget_samples: 109.0 is not of type"),
        ({"stop": "nope"}, StoppingError, "unknown stopping rule 'nope'"),
    ],
)
def test_trial_config_rejects_bad_settings(kwargs: dict, error: type, text: str) -> None:
    args = {"surface": "tiny", "strategy": "gpal", "horizon": "1", "seed": 0, **kwargs}
    with pytest.raises(error) as err:
        TrialConfig(**args)
    assert text in str(err.value)
    assert "\n" not in str(err.value)


def test_numpy_integers_are_integers() -> None:
    config = TrialConfig("tiny", "gpal", "1", np.int64(2), base_seed=np.int64(1), n0=np.int64(3))
    assert (config.seed, config.base_seed, config.n0) == (2, 1, 3)


def test_run_trial_refuses_a_mismatched_surface_and_a_too_small_budget(surface7: Surface) -> None:
    with pytest.raises(TrialConfigError, match="surface"):
        run_trial(surface7, TrialConfig("parabola", "gpal", "1", 0))
    with pytest.raises(TrialConfigError, match="n0 = 10 is not below the budget of 5"):
        run_trial(surface7, TrialConfig("tiny", "gpal", "1", 0, budget_fraction=0.1))
    with pytest.raises(TrialConfigError, match="n0 = 5 is not below the budget of 5"):
        run_trial(surface7, TrialConfig("tiny", "gpal", "1", 0, n0=5, budget_samples=5))


def test_progress_reports_every_sample(surface7: Surface) -> None:
    calls: list[tuple[int, int]] = []
    config = TrialConfig(
        "tiny", "gpal", "1", 0, n0=5, budget_fraction=0.2, fit=FitSettings(iterations=5)
    )
    run_trial(surface7, config, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, 10) for k in range(1, 11)]
