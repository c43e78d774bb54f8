"""Truth-free signals in the trace, the reason a trial ended, and ending a trial early by
a stopping rule (the trace is then a prefix of the budget-bound one)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from gpal.gp.learner import FitRecord
from gpal.gp.model import Hyperparameters
from gpal.stopping import StoppingError, TruthFreeTrace, first_stop, make_rule
from gpal.traces.schema import TIMING_COLUMNS
from gpal.trial.signals import SignalTracker, predictive_nlpd, relative_change
from gpal.trial.simulate import TrialConfig, run_trial

HP = Hyperparameters(constant=0.3, outputscale=2.0, lengthscale1=0.5, lengthscale2=0.4, noise=0.1)


def record(hp: Hyperparameters, refit: bool) -> FitRecord:
    return FitRecord(hyperparameters=hp, refit=refit, seconds=0.0, jitter=0.0, nll=0.0)


def test_nlpd_is_the_gaussian_density_of_the_noisy_observation() -> None:
    # N(y; 1, 0.5 + 0.25) at y = 2: 0.5 log(2 pi 0.75) + 1 / (2 * 0.75)
    assert predictive_nlpd(1.0, 0.5, 0.25, 2.0) == pytest.approx(
        0.5 * math.log(2 * math.pi * 0.75) + 1 / 1.5
    )


def test_hyperparameter_change_is_the_largest_relative_one() -> None:
    new = Hyperparameters(constant=9.0, outputscale=2.2, lengthscale1=0.25, lengthscale2=0.4,
                          noise=0.1)  # fmt: skip
    assert relative_change(new, HP) == pytest.approx(0.5)  # lengthscale1 halved; constant ignored


def test_the_tracker_compares_with_the_previous_model_and_refit() -> None:
    valid = np.array([True, True, False, True])
    tracker = SignalTracker(valid)
    first = SimpleNamespace(
        mean=np.array([1.0, 2.0, 99.0, 3.0]), variance=np.full(4, 0.5), noise=0.25
    )
    tracker.before_update(None, 1, 5.0)
    assert tracker.after_update(first, record(HP, True)) == {  # type: ignore[arg-type]
        "mean_change": None, "hp_change": None, "nlpd_ahead": None,
    }  # fmt: skip
    second = SimpleNamespace(
        mean=np.array([1.0, 2.0, -50.0, 6.0]), variance=np.full(4, 0.1), noise=0.25
    )
    tracker.before_update(first, 3, 4.0)  # type: ignore[arg-type]
    got = tracker.after_update(second, record(HP, False))  # type: ignore[arg-type]
    assert got["mean_change"] == pytest.approx(math.sqrt(9 / 3))  # the invalid cell is left out
    assert got["hp_change"] is None  # not a refit
    assert got["nlpd_ahead"] == pytest.approx(predictive_nlpd(3.0, 0.5, 0.25, 4.0))
    moved = Hyperparameters(**{**HP.__dict__, "noise": 0.15})
    got = tracker.after_update(second, record(moved, True))  # type: ignore[arg-type]
    assert got["mean_change"] == 0.0 and got["hp_change"] == pytest.approx(0.5)


@pytest.fixture(scope="module")
def full(make_surface, cheap_fit) -> tuple[object, TrialConfig, pd.DataFrame]:
    surface = make_surface(7)
    config = TrialConfig("tiny", "gpal", "global", seed=1, n0=4, budget_fraction=0.6, fit=cheap_fit)
    return surface, config, run_trial(surface, config)


def test_a_trace_records_the_signals_and_why_it_ended(full) -> None:
    _, _, trace = full
    models = trace[trace.rmse_true.notna()]
    assert models.mean_change.isna().tolist() == [True] + [False] * (len(models) - 1)
    assert models.nlpd_ahead.isna().tolist() == [True] + [False] * (len(models) - 1)
    assert models.hp_change.notna().sum() == len(models) - 1  # paper mode: a refit every step
    assert trace.stop_reason.iloc[:-1].isna().all() and trace.stop_reason.iloc[-1] == "budget"
    assert len(trace) == math.ceil(0.6 * 49)


def test_a_stopping_rule_ends_the_trial_where_the_evaluation_says(full) -> None:
    surface, config, trace = full
    ratio = trace.var_max / trace.outputscale  # a threshold that this trial crosses halfway
    settings = {"variance_ratio": {"threshold": float(ratio.quantile(0.5))}}
    stop = first_stop(
        make_rule("variance_ratio", settings).stop_flags(TruthFreeTrace.from_frame(trace))
    )
    assert stop is not None and stop < len(trace) - 1
    early = run_trial(surface, TrialConfig(**{**config.__dict__, "stop": "variance_ratio",
                                              "stopping": settings}))  # fmt: skip
    assert len(early) == stop + 1 and early.stop_reason.iloc[-1] == "rule:variance_ratio"
    columns = [c for c in trace.columns if c not in (*TIMING_COLUMNS, "stop_reason")]
    pd.testing.assert_frame_equal(early[columns], trace[columns].iloc[: stop + 1], check_exact=True)


def test_variance_stop_still_ends_a_trial_and_says_so(make_surface, cheap_fit) -> None:
    surface = make_surface(5)
    config = TrialConfig("tiny", "gpal", "1", seed=3, n0=3, variance_stop=0.5, fit=cheap_fit)
    trace = run_trial(surface, config)
    assert trace.stop_reason.iloc[-1] == "variance_stop" and len(trace) < 13


def test_a_path_that_runs_out_says_so(make_surface, cheap_fit) -> None:
    surface = make_surface(5)
    config = TrialConfig("tiny", "spiral", "2", seed=0, n0=3, budget_fraction=1.0, fit=cheap_fit)
    trace = run_trial(surface, config)
    assert len(trace) < 25 and trace.stop_reason.iloc[-1] == "path_end"


def test_an_unknown_rule_or_parameter_is_refused_before_the_trial(cheap_fit) -> None:
    with pytest.raises(StoppingError, match="unknown stopping rule 'never'"):
        TrialConfig("tiny", "gpal", "1", seed=0, stop="never", fit=cheap_fit)
    with pytest.raises(StoppingError, match="'limit'"):
        TrialConfig("tiny", "gpal", "1", seed=0, stop="mean_change",
                    stopping={"mean_change": {"limit": 1}}, fit=cheap_fit)  # fmt: skip
