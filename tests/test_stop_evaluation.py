"""The stopping evaluation on hand-made trials: how a stop is judged, the seed split, and
that parameters are chosen on the choosing half only."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_stopping import hand_made

from gpal.stopping import RULES, TruthFreeTrace
from gpal.stopping.evaluation import (
    CHOOSE,
    HELD_OUT,
    Trial,
    candidate_settings,
    evaluate,
    outcome,
    split_seeds,
)
from gpal.stopping.figures import goal_reached, goal_table, summarise

ROWS = 60


def make_trial(
    seed: int = 0,
    converge: int | None = 30,
    strategy: str = "gpal",
    rmse: np.ndarray | None = None,
    **columns: np.ndarray,
) -> Trial:
    """A 60-sample trial whose variance ratio falls linearly from 1 (row 2) to 0 (row 59),
    converged at ``converge`` samples (None: never), with true RMSE ``rmse``."""
    rows = np.arange(ROWS)
    ratio = np.clip(1 - (rows - 2) / (ROWS - 3), 0, 1)
    frame = hand_made(ROWS, seed=seed, var_max=ratio, outputscale=np.ones(ROWS), **columns)
    rmse = np.where(rows < 20, 1.0, 0.5) if rmse is None else rmse
    at_converge = None if converge is None else float(rmse[converge - 1])
    return Trial(
        keys=("tiny", strategy, "1", seed),
        signals=TruthFreeTrace.from_frame(frame),
        samples=rows + 1,
        rmse_true=rmse,
        distance_cum=np.arange(ROWS, dtype=float),
        converged=converge is not None,
        converge_samples=converge,
        rmse_at_converge=at_converge,
    )


def test_a_stop_after_convergence_within_20_percent_meets_the_goal() -> None:
    trial = make_trial(converge=30)
    got = outcome(trial, 32)  # row 32 = 33 samples
    assert got["stopped"] and got["stop_samples"] == 33 and got["lag"] == 3
    assert got["lag_fraction"] == pytest.approx(0.1) and got["within"] and not got["false_stop"]
    assert got["excess"] == pytest.approx(0.0) and got["meets"]
    assert got["samples_saved"] == pytest.approx(27 / 60)
    assert got["distance_saved"] == pytest.approx((59 - 32) / 59)


def test_a_stop_before_convergence_is_false_even_within_20_percent() -> None:
    got = outcome(make_trial(converge=30), 27)  # 28 samples: 2 early
    assert got["lag"] == -2 and got["within"] and got["false_stop"] and not got["meets"]


def test_excess_rmse_at_an_early_stop_counts() -> None:
    rmse = np.linspace(2.0, 1.0, ROWS)
    trial = make_trial(converge=30, rmse=rmse)
    got = outcome(trial, 34)
    assert got["excess"] == pytest.approx(rmse[34] / rmse[29] - 1)
    late = outcome(trial, 35)  # 36 samples: 20 % late, excess negative
    assert late["within"] and late["meets"]
    too_late = outcome(trial, 36)
    assert not too_late["within"] and not too_late["meets"]


def test_a_rule_that_never_fires_stops_at_the_end_of_the_trace() -> None:
    trial = make_trial(converge=30)
    for stop in (None, ROWS - 1):  # a flag at the last sample saves nothing
        got = outcome(trial, stop)
        assert not got["stopped"] and got["stop_samples"] == ROWS and got["lag"] == ROWS - 30
        assert got["samples_saved"] == 0 and not got["false_stop"] and not got["meets"]


def test_in_a_trial_that_never_converged_any_stop_is_false() -> None:
    trial = make_trial(converge=None)
    stopped = outcome(trial, 10)
    assert stopped["false_stop"] and not stopped["meets"] and stopped["lag"] is None
    kept = outcome(trial, None)
    assert not kept["false_stop"] and kept["meets"]


def test_seeds_alternate_between_the_halves_in_sorted_order() -> None:
    assert split_seeds([5, 3, 1, 0, 2, 4, 4]) == {
        0: CHOOSE, 1: HELD_OUT, 2: CHOOSE, 3: HELD_OUT, 4: CHOOSE, 5: HELD_OUT,
    }  # fmt: skip
    assert split_seeds([12, 40, 7]) == {7: CHOOSE, 12: HELD_OUT, 40: CHOOSE}


def test_candidates_are_the_product_of_the_values_over_the_configured_base() -> None:
    grids = {
        "variance_ratio": {"threshold": [0.1, 0.2], "window": [1, 3, 5]},
        "mean_change": {"threshold": [0.01]},
    }
    base = {"mean_change": {"window": 7}}
    got = candidate_settings("variance_ratio", grids, base)
    assert len(got) == 6 and got[0] == {**base, "variance_ratio": {"threshold": 0.1, "window": 1}}
    combined = candidate_settings("all_of", grids, base)
    assert len(combined) == 6
    assert all(c["mean_change"] == {"window": 7, "threshold": 0.01} for c in combined)
    assert candidate_settings("loo_settle", grids, base) == [{**base, "loo_settle": {}}]


def ratio_at(samples: int) -> float:
    """The variance ratio of :func:`make_trial` at ``samples`` samples."""
    return 1 - (samples - 1 - 2) / (ROWS - 3)


def test_parameters_are_chosen_on_the_choosing_half_only() -> None:
    """The choosing seeds converge at 30 samples, the held-out ones at 50: the threshold
    chosen is the one that fits 30, and the held-out trials then show false stops."""
    early, late = ratio_at(30) - 1e-9, ratio_at(50) - 1e-9
    grids = {"variance_ratio": {"threshold": [late, early]}}
    trials = [make_trial(seed, converge=30 if seed % 2 == 0 else 50) for seed in range(6)]
    evaluation = evaluate(trials, ["gpal"], grids)
    chosen = evaluation.chosen.set_index("rule").loc["variance_ratio"]
    assert json.loads(chosen.parameters)["variance_ratio"]["threshold"] == early
    assert chosen.choosing_share_meeting_goal == 1.0 and chosen.choosing_trials == 3
    goals = goal_table(evaluation).set_index("rule").loc["variance_ratio"]
    assert goals.trials == 3 and goals.false_stops == 1.0 and not goals.goal_reached
    # moving the held-out trials' convergence changes what is reported, not what is chosen
    flipped = [make_trial(s, converge=30) for s in range(6)]
    again = evaluate(flipped, ["gpal"], grids).chosen.set_index("rule")
    assert again.loc["variance_ratio"].parameters == chosen.parameters
    reached = goal_table(evaluate(flipped, ["gpal"], grids)).set_index("rule")
    assert reached.loc["variance_ratio"].goal_reached


def test_every_registered_rule_is_evaluated_on_every_trial_of_every_strategy() -> None:
    trials = [make_trial(s) for s in range(4)] + [make_trial(0, strategy="spiral")]
    evaluation = evaluate(trials, ["gpal"], {})
    assert sorted(evaluation.chosen.rule) == sorted(RULES)
    assert len(evaluation.outcomes) == len(RULES) * len(trials)
    spiral = evaluation.outcomes[evaluation.outcomes.strategy == "spiral"]
    assert set(spiral.half) == {HELD_OUT}  # nothing is chosen on it, so all of it is reported


def test_a_rule_without_its_signals_is_not_evaluated() -> None:
    trials = [make_trial(s, mean_change=np.full(ROWS, np.nan)) for s in range(4)]
    evaluation = evaluate(trials, ["gpal"], {})
    rows = evaluation.outcomes.set_index("rule")
    assert not rows.loc["mean_change"].evaluable.any() and rows.loc["loo_settle"].evaluable.all()
    summary = summarise(evaluation.outcomes[evaluation.outcomes.rule == "mean_change"])
    assert summary["evaluated"] == 0 and summary["within_20pct"] is None
    assert not goal_reached(summary)
