"""The fast-vs-paper acceptance rule (parts 1-4) on hand-made inputs, and the shadow fits."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd
import pytest

from gpal.data.surfaces import Surface
from gpal.database.metrics import SurfaceFacts
from gpal.gp.schedule import FitSettings
from gpal.traces.schema import TIMING_COLUMNS
from gpal.trial.simulate import TrialConfig, run_trial
from gpal.validation import rule as fit_rule
from gpal.validation import shadow
from gpal.validation.rule import Verdict

FACTS = SurfaceFacts(cells=441, truth_min=0.0, truth_max=2.0, argmin_x1=0, argmin_x2=0, dx=0.1)


def test_margin_is_half_the_paper_iqr_with_a_floor_per_metric() -> None:
    wide = np.array([10.0, 20.0, 30.0, 40.0, 50.0])  # IQR 20
    narrow = np.full(5, 3.0)
    assert fit_rule.margin("samples_to_converge", wide, FACTS) == 10.0
    assert fit_rule.margin("samples_to_converge", narrow, FACTS) == 2.0
    assert fit_rule.margin("distance_to_converge", narrow, FACTS) == pytest.approx(0.2)
    assert fit_rule.margin("final_rmse", narrow, FACTS) == pytest.approx(0.02)
    assert fit_rule.margin("rmse_at_converge", narrow, FACTS) == pytest.approx(0.02)
    assert fit_rule.margin("converged", wide, FACTS) == pytest.approx(2 / 12)


def test_hodges_lehmann_is_the_median_of_walsh_averages() -> None:
    assert fit_rule.hodges_lehmann(np.array([1.0, 2.0, 3.0])) == 2.0
    assert fit_rule.hodges_lehmann(np.array([0.0, 0.0, 10.0])) == 2.5  # 0 0 5 0 5 10
    batch = fit_rule.hodges_lehmann(np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 10.0]]))
    np.testing.assert_array_equal(batch, [2.0, 2.5])


def _cell(diffs: list[float], metric: str = "samples_to_converge") -> fit_rule.Cell:
    paper = np.linspace(50.0, 60.0, len(diffs))  # IQR 5 (12 pairs) -> d = max(2.5, 2)
    return fit_rule.judge_cell("s", "3", metric, paper, paper + np.array(diffs), FACTS)


def test_a_cell_with_too_few_pairs_is_not_counted() -> None:
    cell = _cell([1.0] * (fit_rule.MIN_PAIRS - 1))
    assert cell.status == "too few pairs" and not cell.counted and not cell.flagged


def test_identical_modes_give_no_flag_and_a_large_consistent_shift_does() -> None:
    same = _cell([0.0] * 12)
    assert same.counted and same.shift == 0 and not same.flagged and same.q == 0.0
    shifted = _cell([10.0] * 12)  # d = 2.5: half the IQR (52.5 to 57.5) of the paper values
    assert shifted.margin == pytest.approx(2.5)
    assert shifted.flagged and shifted.shift == 10.0
    # q by brute force over the 4096 sign patterns, written out independently
    flags = 0
    for pattern in range(2**12):
        signs = np.array([1.0 if pattern >> k & 1 else -1.0 for k in range(12)])
        walsh = [(a + b) / 2 for i, a in enumerate(10 * signs) for b in (10 * signs)[i:]]
        flags += abs(np.median(walsh)) > 2.5
    assert shifted.q == pytest.approx(flags / 2**12)
    assert shifted.shift_p == pytest.approx(2 / 2**12)
    cells = fit_rule.judge_cells(
        pd.DataFrame(
            [
                {"mode": mode, "surface": "s", "horizon": "3", "seed": seed, "final_rmse": value}
                | {m: 1.0 for m in fit_rule.METRICS if m != "final_rmse"}
                for seed in range(12)
                for mode, value in (("paper", 1.0 + 0.01 * seed), ("fast", 1.5 + 0.01 * seed))
            ]
        ),
        lambda name: FACTS,
    )
    big = [c for c in cells if c.big]
    assert [c.metric for c in big] == ["final_rmse"]  # shift 0.5 > 2 d = 0.04, p tiny


def test_the_rate_shift_is_the_difference_of_counts_over_the_pairs() -> None:
    paper = np.zeros(12)
    fast = np.array([1.0, 1.0, 1.0] + [0.0] * 9)  # 3 more converged of 12: above 2 of 12
    cell = fit_rule.judge_cell("s", "3", "converged", paper, fast, FACTS)
    assert cell.shift == pytest.approx(3 / 12) and cell.flagged
    two = fit_rule.judge_cell(
        "s", "3", "converged", paper, np.array([1.0, 1.0] + [0.0] * 10), FACTS
    )
    assert not two.flagged  # exactly 2 of 12 does not exceed the margin


def test_systematic_test_passes_for_noise_and_fails_for_a_bias() -> None:
    rng = np.random.default_rng(1)
    noise = [_cell(list(rng.normal(0.0, 1.0, 12))) for _ in range(6)]
    bias = [_cell(list(rng.normal(1.5, 1.0, 12))) for _ in range(6)]
    (p_noise,) = [t.p for t in fit_rule.systematic_tests(noise, draws=2000) if t.cells]
    (p_bias,) = [t.p for t in fit_rule.systematic_tests(bias, draws=2000) if t.cells]
    assert p_noise > 0.05 and p_bias < 0.01
    tests = fit_rule.systematic_tests(bias, draws=2000)
    assert not fit_rule.systematic_passed(tests)
    assert fit_rule.systematic_passed(fit_rule.systematic_tests(noise, draws=2000))


def test_holm_multiplies_the_smallest_p_by_the_count_and_keeps_order() -> None:
    assert fit_rule.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert np.isnan(fit_rule.holm([np.nan, 0.5])[0])


def test_chance_test_compares_flags_with_a_poisson_binomial_percentile() -> None:
    def cell(flagged: bool, q: float) -> fit_rule.Cell:
        return fit_rule.Cell("s", "1", "final_rmse", 12, 1.0, 0.0, 2.0 if flagged else 0.0,
                             flagged, False, q, 0.5, "counted")  # fmt: skip

    # Binomial(4, 0.5): P(X <= 3) = 15/16 < 0.95, so the 95th percentile is 4.
    four = fit_rule.chance_test([cell(True, 0.5)] * 4)
    assert (four.limit, four.flagged, four.passed) == (4, 4, True)
    rare = fit_rule.chance_test([cell(True, 0.01)] * 2 + [cell(False, 0.01)] * 8)
    assert rare.limit == 1 and not rare.passed


def test_claims_agreement_lists_both_verdicts_and_values() -> None:
    paper = pd.DataFrame(
        {
            "surface": ["a", "a"],
            "claim": ["x", "y"],
            "paper": ["1", "2"],
            "ours": ["1.0", "5.0"],
            "verdict": ["reproduced", "not"],
        }
    )
    fast = paper.assign(ours=["1.1", "2.1"], verdict=["reproduced", "reproduced"])
    table = fit_rule.claims_agreement(paper, fast)
    assert list(table["agree"]) == [True, False]
    row = table[~table["agree"]].iloc[0]
    assert (row["ours_paper_mode"], row["ours_fast_mode"]) == ("5.0", "2.1")


def test_verdict_passes_only_when_every_part_passes() -> None:
    assert Verdict(True, True, True, True).passed
    assert "may become the default" in Verdict(True, True, True, True).line()
    for parts in ((False, True, True, True), (True, True, None, True), (True, True, True, False)):
        verdict = Verdict(*parts)
        assert not verdict.passed and "may NOT become" in verdict.line()
    assert "3 claims not run" in Verdict(True, True, None, True).line()


def test_shadow_points_follow_the_schedule() -> None:
    settings = FitSettings(mode="fast", dense_until=50)
    assert [n for n in range(1, 301) if shadow.due(n, settings, 50)] == [100, 150, 200, 250, 300]


def test_shadow_summary_counts_points_within_the_tolerance() -> None:
    points = pd.DataFrame(
        {"relative_difference": [0.0] * 9 + [0.5], "next_fast": [1] * 10, "next_paper": [1] * 10}
    )
    result = shadow.summary(points)
    assert (result["points"], result["within"], result["passed"]) == (10, 9, True)
    worse = points.assign(relative_difference=[0.0] * 8 + [0.5, 0.11])
    assert not shadow.summary(worse)["passed"]
    assert not shadow.summary(points.iloc[:0])["passed"]


def test_shadow_fits_record_both_models_and_never_steer(
    make_surface: Callable[..., Surface],
) -> None:
    surface = make_surface(5)
    fit = FitSettings(mode="fast", iterations=5, dense_until=5, refit_growth=0.25, cost_knee=6)
    config = TrialConfig("tiny", "gpal", "1", seed=3, n0=3, fit=fit)
    observer = shadow.ShadowFits(surface, fit, every=2)
    watched = run_trial(surface, config, observer=observer)
    alone = run_trial(surface, config)
    columns = [c for c in alone.columns if c not in TIMING_COLUMNS]
    pd.testing.assert_frame_equal(watched[columns], alone[columns])
    points = observer.frame()
    assert list(points["n"]) == [n for n in range(6, len(alone) + 1) if n % 2 == 0]
    rows = alone.set_index("step")
    for point in points.itertuples():
        assert point.rmse_fast == pytest.approx(rows.loc[point.n - 1, "rmse_true"], rel=1e-12)
        assert point.fast_lengthscale1 == pytest.approx(rows.loc[point.n - 1, "lengthscale1"])
    refitted = points[points["fast_refit"]]  # a fast refit is the paper fit: same model
    np.testing.assert_allclose(refitted["rmse_fast"], refitted["rmse_paper"], rtol=1e-6)
