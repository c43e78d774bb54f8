"""The 2 % settling rule and the per-trial metrics row, on hand-made curves and traces."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from gpal.database.metrics import MIN_SETTLED, SurfaceFacts, settle, trial_metrics

# e0 = 1.0, ef = 0.1, band = 0.02 * 0.9 = 0.018: 0.15 is outside, 0.11 is inside.
HEAD = [1.0, 0.6, 0.3, 0.15, 0.11]


def test_default_min_settled_is_ten() -> None:
    assert MIN_SETTLED == 10


def test_settles_with_exactly_min_settled_models() -> None:
    curve = HEAD + [0.1] * 9  # models 4..13 lie in the band: 10 of them
    result = settle(np.array(curve))
    assert result.converged
    assert result.settle_index == 4
    assert (result.e0, result.ef) == (1.0, 0.1)
    assert result.band == pytest.approx(0.018)


def test_settles_too_late_for_min_settled() -> None:
    curve = HEAD + [0.1] * 8  # only 9 models in [s, K]
    result = settle(np.array(curve))
    assert result.settle_index == 4
    assert not result.converged
    assert settle(np.array(curve), min_settled=9).converged


def test_settle_index_is_the_last_exit_not_the_first_entry() -> None:
    # enters the band at k = 1, leaves at k = 3 (0.5), re-enters at k = 4 for good
    curve = [1.0, 0.1, 0.1, 0.5, *[0.1] * 12]
    result = settle(np.array(curve))
    assert result.settle_index == 4
    assert result.converged
    # a point just inside the band edge counts as settled
    edge = [1.0, 0.3, 0.1 + 0.018 - 1e-12, *[0.1] * 10]
    assert settle(np.array(edge)).settle_index == 2


def test_oscillating_curve_never_settles() -> None:
    curve = [1.0, *[0.5, 0.9] * 10, 0.5]
    result = settle(np.array(curve))
    assert result.settle_index == len(curve) - 1  # only the last model is "in the band"
    assert not result.converged


@pytest.mark.parametrize(
    "curve",
    [[0.5, 0.4, 0.6, *[0.6] * 12], [0.3] * 15, [0.2, 0.1, *[0.1] * 5, 0.2 + 1e-9]],
)
def test_no_convergence_when_e0_is_not_above_ef(curve: list[float]) -> None:
    result = settle(np.array(curve))
    assert not result.converged
    assert result.settle_index is None
    assert result.e0 <= result.ef


def test_empty_or_nan_curve_does_not_converge() -> None:
    assert not settle(np.array([])).converged
    result = settle(np.array([1.0, np.nan, *[0.1] * 12]))
    assert not result.converged and result.settle_index is None


FACTS = SurfaceFacts(cells=100, truth_min=-1.0, truth_max=1.0, argmin_x1=0.0, argmin_x2=0.0, dx=0.1)


def _trace(n0: int = 3) -> pd.DataFrame:
    """16 samples; models from step n0 - 1 = 2 on (14 models), RMSE curve settles at k = 4."""
    rmse = HEAD + [0.1] * 9
    steps = np.arange(16)
    model = steps >= n0 - 1
    rmse_col = np.full(16, np.nan)
    rmse_col[model] = rmse
    loo = np.full(16, np.nan)
    loo[model] = [0.4, 0.2] * 7  # oscillates: never settles
    argmin_x1 = np.where(model, 0.3, np.nan)
    argmin_x2 = np.where(model, 0.4, np.nan)
    argmin_x1[-2] = 0.9  # only the final model's argmin counts
    return pd.DataFrame(
        {
            "surface": "tiny",
            "strategy": "gpal",
            "horizon": "1",
            "seed": 7,
            "step": steps,
            "distance_cum": 0.25 * steps,
            "rmse_true": rmse_col,
            "loo_rmse": loo,
            "pred_argmin_x1": argmin_x1,
            "pred_argmin_x2": argmin_x2,
        }
    )


def test_trial_metrics_on_a_hand_made_trace() -> None:
    m = trial_metrics(_trace(), FACTS)
    assert (m["surface"], m["strategy"], m["horizon"], m["seed"]) == ("tiny", "gpal", "1", 7)
    assert m["samples_total"] == 16
    assert m["distance_total"] == pytest.approx(0.25 * 15)
    assert m["models"] == 14
    assert m["converged"] is True
    assert m["settle_index"] == 4
    # model k = 4 was fitted after step 2 + 4 = 6, i.e. on 7 samples
    assert m["samples_to_converge"] == 7
    assert m["fraction_to_converge"] == pytest.approx(0.07)
    assert m["distance_to_converge"] == pytest.approx(0.25 * 6)
    assert m["rmse_at_converge"] == pytest.approx(0.11)
    assert m["nrmse_at_converge"] == pytest.approx(0.11 / 2.0)
    assert m["e_c"] == pytest.approx(0.1 + 0.018)
    assert (m["e0"], m["ef"], m["final_rmse"]) == (1.0, 0.1, 0.1)
    assert m["e0_over_ef"] == pytest.approx(10.0)
    assert m["final_nrmse"] == pytest.approx(0.05)
    assert m["min_error"] == pytest.approx(0.5)  # |(0.3, 0.4) - (0, 0)|
    assert m["loo_converged"] is False
    assert m["loo_samples_to_converge"] is None
    assert m["loo_distance_to_converge"] is None


def test_trial_metrics_sorts_by_step() -> None:
    trace = _trace()
    shuffled = trace.sample(frac=1.0, random_state=0)
    assert shuffled["step"].tolist() != trace["step"].tolist()
    assert trial_metrics(shuffled, FACTS) == trial_metrics(trace, FACTS)


def test_trial_metrics_not_converged_leaves_convergence_fields_empty() -> None:
    m = trial_metrics(_trace(), FACTS, min_settled=11)
    assert m["converged"] is False
    assert m["settle_index"] is None
    assert m["samples_to_converge"] is None
    assert m["distance_to_converge"] is None
    assert m["rmse_at_converge"] is None
    assert m["e0_over_ef"] == pytest.approx(10.0)  # still reported
