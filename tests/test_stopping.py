"""Stopping rules on hand-made traces: what each one stops at, that every registered rule
is causal and blind to the truth, and that bad parameters are one-line errors."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np
import pandas as pd
import pytest

from gpal import stopping
from gpal.database.metrics import settle
from gpal.stopping import (
    OTHER_COLUMNS,
    RULES,
    SIGNAL_COLUMNS,
    TRUTH_COLUMNS,
    SignalMissingError,
    StoppingError,
    TruthColumnError,
    TruthFreeTrace,
    first_stop,
    held,
    make_rule,
)
from gpal.stopping.evaluation import Trial, stops
from gpal.traces.schema import TRACE_SCHEMA

N0 = 3  # models from the 3rd sample on: rows 0 and 1 hold no model


def hand_made(rows: int = 40, seed: int = 0, **columns: np.ndarray) -> pd.DataFrame:
    """A trace of ``rows`` samples with every schema column: random but plausible model
    columns (NaN before the first model) unless given in ``columns``."""
    rng = np.random.default_rng(seed)
    y_obs = columns.pop("y_obs", rng.normal(size=rows))
    frame = pd.DataFrame({"step": np.arange(rows), "y_obs": y_obs})
    model = np.arange(rows) >= N0 - 1
    defaults = {
        "loo_rmse": 1.0 / np.sqrt(1 + np.arange(rows)) + 0.01 * rng.random(rows),
        "mean_change": 0.1 * rng.random(rows),
        "var_max": rng.random(rows),
        "outputscale": 1.0 + rng.random(rows),
        "hp_change": rng.random(rows),
        "nlpd_ahead": rng.normal(size=rows),
    }
    for name in TRACE_SCHEMA.names:
        if name in frame:
            continue
        values = columns.get(name, defaults.get(name, rng.random(rows)))
        values = np.asarray(values, dtype=np.float64).copy()
        if name not in ("y_obs", "distance", "distance_cum", "x1", "x2", "cell", "y_true"):
            values[~model] = np.nan
        frame[name] = values
    frame["mean_change"] = frame["mean_change"].where(np.arange(rows) > N0 - 1)  # none at first
    return frame


def flags(name: str, frame: pd.DataFrame, **params: object) -> np.ndarray:
    return make_rule(name, {name: params}).stop_flags(TruthFreeTrace.from_frame(frame))


def test_every_trace_column_is_either_a_signal_a_truth_column_or_neither() -> None:
    groups = [set(SIGNAL_COLUMNS), set(TRUTH_COLUMNS), set(OTHER_COLUMNS)]
    assert set().union(*groups) == set(TRACE_SCHEMA.names)
    assert sum(map(len, groups)) == len(TRACE_SCHEMA.names)  # disjoint


def test_the_view_refuses_truth_columns_and_holds_none() -> None:
    frame = hand_made()
    view = TruthFreeTrace.from_frame(frame)
    for name in TRUTH_COLUMNS:
        with pytest.raises(TruthColumnError, match=name):
            view[name]
    with pytest.raises(StoppingError, match="not a signal column"):
        view["step_seconds"]
    np.testing.assert_array_equal(view["loo_rmse"], frame["loo_rmse"].to_numpy())


class ReadsTheTruth:
    """A rule that peeks at the true RMSE: it must fail wherever rules are applied."""

    name: ClassVar[str] = "peek"
    needs: tuple[str, ...] = ("loo_rmse",)

    def stop_flags(self, trace: TruthFreeTrace) -> np.ndarray:
        return trace["rmse_true"] < 0.1


def test_a_rule_that_reads_a_truth_column_fails() -> None:
    frame = hand_made()
    view = TruthFreeTrace.from_frame(frame)
    with pytest.raises(TruthColumnError, match="rmse_true"):
        ReadsTheTruth().stop_flags(view)
    truth = frame.rmse_true.to_numpy()
    trial = Trial(("s", "gpal", "1", 0), view, frame.step.to_numpy() + 1, truth,
                  frame.distance_cum.to_numpy(), False, None, None)  # fmt: skip
    with pytest.raises(TruthColumnError):  # the evaluation hands rules the same view
        stops(ReadsTheTruth(), [trial])


@pytest.mark.parametrize("name", sorted(RULES))
def test_no_registered_rule_sees_the_truth(name: str) -> None:
    """Scrambling every truth column changes no registered rule's stops."""
    frame = hand_made(60)
    scrambled = frame.copy()
    rng = np.random.default_rng(1)
    for column in TRUTH_COLUMNS:
        scrambled[column] = rng.permutation(scrambled[column].to_numpy()) * 7.0
    rule = make_rule(name)
    np.testing.assert_array_equal(
        rule.stop_flags(TruthFreeTrace.from_frame(frame)),
        rule.stop_flags(TruthFreeTrace.from_frame(scrambled)),
    )


#: Per rule, parameter settings (over LOOSE) that stop on the hand-made trace below.
CAUSAL_CASES = {
    "loo_settle": [{}, {"band_fraction": 0.5, "window": 3}],
    "mean_change": [{}, {"threshold": 0.05, "window": 2}],
    "variance_ratio": [{}, {"threshold": 0.5, "window": 3}],
    "all_of": [{}, {"rules": ["loo_settle", "variance_ratio"]}],
}
LOOSE = {
    "loo_settle": {"band_fraction": 0.3, "window": 3},
    "mean_change": {"threshold": 0.08, "window": 2},
    "variance_ratio": {"threshold": 0.6},
}


def test_every_registered_rule_has_causal_cases() -> None:
    assert set(CAUSAL_CASES) == set(RULES)


@pytest.mark.parametrize("name", sorted(CAUSAL_CASES))
def test_every_rule_decides_from_the_rows_so_far(name: str) -> None:
    """A rule's flag at row i is the same on the whole trace and on its first i + 1 rows,
    so a running trial stops where the evaluation says it would."""
    view = TruthFreeTrace.from_frame(hand_made(50, seed=2))
    for params in CAUSAL_CASES[name]:
        rule = make_rule(name, {**LOOSE, name: {**LOOSE.get(name, {}), **params}})
        whole = rule.stop_flags(view)
        assert whole.any(), (name, params)  # the case exercises a stop
        for rows in range(1, len(view) + 1):
            np.testing.assert_array_equal(rule.stop_flags(view.head(rows)), whole[:rows])


def test_held_needs_the_condition_on_every_row_of_the_window() -> None:
    condition = np.array([1, 1, 0, 1, 1, 1, 0, 1], dtype=bool)
    assert held(condition, 1).tolist() == condition.tolist()
    assert np.flatnonzero(held(condition, 3)).tolist() == [5]
    assert not held(condition, 4).any()
    assert held(np.array([], dtype=bool), 2).size == 0


def test_loo_settle_stops_when_the_curve_so_far_would_count_as_settled() -> None:
    loo = np.r_[np.nan, np.nan, np.linspace(1.0, 0.5, 10), np.full(8, 0.5)]
    frame = hand_made(20, loo_rmse=loo)
    # models fall until row 11 (0.5), then stay: with window 5 the curve up to row 15 has
    # its last five models equal and e0 > ek, so row 15 is the first stop
    got = flags("loo_settle", frame, window=5)
    assert first_stop(got) == 15
    rng = np.random.default_rng(3)
    curve = np.r_[np.nan, np.nan, 1.0 / (1 + np.arange(60)) + 0.002 * rng.random(60)]
    got = flags("loo_settle", hand_made(62, loo_rmse=curve), band_fraction=0.05, window=7)
    expected = [settle(curve[2 : i + 1], 7, 0.05).converged if i >= 2 else False for i in range(62)]
    assert got.tolist() == expected and got.any()


def test_mean_change_stops_after_window_small_changes_relative_to_the_spread() -> None:
    y = np.tile([0.0, 2.0], 15)  # spread (sd) 1 from the second sample on
    change = np.r_[np.nan, np.nan, np.nan, np.full(10, 0.5), 0.005, 0.005, 0.5, np.full(14, 0.005)]
    frame = hand_made(30, y_obs=y, mean_change=change)
    assert first_stop(flags("mean_change", frame, threshold=0.01, window=2)) == 14
    assert first_stop(flags("mean_change", frame, threshold=0.01, window=3)) == 18
    assert first_stop(flags("mean_change", frame, threshold=0.001, window=1)) is None
    flat = hand_made(30, y_obs=np.zeros(30), mean_change=np.full(30, 0.0))
    assert first_stop(flags("mean_change", flat, threshold=0.01, window=1)) is None  # no spread


def test_variance_ratio_compares_the_largest_variance_with_the_output_scale() -> None:
    var_max = np.r_[np.nan, np.nan, np.linspace(2.0, 0.1, 20)]
    frame = hand_made(22, var_max=var_max, outputscale=np.full(22, 2.0))
    ratio = var_max / 2.0
    first = int(np.flatnonzero(ratio < 0.3)[0])
    assert first_stop(flags("variance_ratio", frame, threshold=0.3)) == first
    assert first_stop(flags("variance_ratio", frame, threshold=0.3, window=4)) == first + 3


def test_all_of_stops_once_every_member_has_fired() -> None:
    rows = np.arange(40)
    small_change = np.where(rows >= 10, 0.001, 0.5)
    small_variance = np.where(rows >= 20, 0.01, 1.0)
    settings = {"mean_change": {"window": 1}, "variance_ratio": {"window": 1}}
    for change, variance, expected in (
        (small_change, small_variance, 20),
        (np.where(rows >= 20, 0.005, 0.5), np.where(rows >= 10, 0.01, 1.0), 20),
    ):
        frame = hand_made(40, y_obs=np.tile([0.0, 2.0], 20), mean_change=change,
                          var_max=variance, outputscale=np.ones(40))  # fmt: skip
        view = TruthFreeTrace.from_frame(frame)
        members = [first_stop(make_rule(m, settings).stop_flags(view)) for m in settings]
        combined = make_rule("all_of", settings)
        assert first_stop(combined.stop_flags(view)) == expected == max(members)  # type: ignore[type-var]
    assert combined.needs == ("mean_change", "y_obs", "var_max", "outputscale")
    assert first_stop(make_rule("all_of", {**settings, "variance_ratio": {"threshold": 1e-9}})
                      .stop_flags(view)) is None  # fmt: skip


def test_a_signal_an_older_trace_lacks_is_named() -> None:
    frame = hand_made().drop(columns=["mean_change"])
    view = TruthFreeTrace.from_frame(frame)
    assert not view.recorded("mean_change") and view.recorded("loo_rmse")
    with pytest.raises(SignalMissingError, match="mean_change"):
        flags("mean_change", frame)
    nulls = TruthFreeTrace.from_frame(hand_made().assign(mean_change=None))
    assert not nulls.recorded("mean_change")  # as the database holds an older trace
    assert not flags("mean_change", hand_made().assign(mean_change=None)).any()


BAD_SETTINGS = {
    "unknown rule": ("never", {}, ["unknown stopping rule 'never'", "mean_change"]),
    "unknown parameter": (
        "mean_change", {"mean_change": {"tolerance": 1}}, ["'tolerance'", "threshold, window"]
    ),
    "negative threshold": (
        "variance_ratio", {"variance_ratio": {"threshold": -1}}, ["threshold = -1", "positive"]
    ),
    "fractional window": (
        "loo_settle", {"loo_settle": {"window": 2.5}}, ["window = 2.5", "positive integer"]
    ),
    "one member": ("all_of", {"all_of": {"rules": ["mean_change"]}}, ["two or more"]),
    "nested": ("all_of", {"all_of": {"rules": ["all_of", "mean_change"]}}, ["other than all_of"]),
    "bad member": ("all_of", {"all_of": {"rules": ["mean_change", "nope"]}}, ["'nope'"]),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD_SETTINGS))
def test_bad_rule_settings_are_one_line_errors(case: str) -> None:
    name, settings, needles = BAD_SETTINGS[case]
    with pytest.raises(StoppingError) as err:
        make_rule(name, settings)
    message = str(err.value)
    assert "\n" not in message and all(n in message for n in needles), message


def test_the_config_schema_takes_the_stopping_rules_from_the_registry() -> None:
    """The stopping part of the config schema is built from the registered rules: a rule
    registered here is accepted with its parameters, and a bad value, an unknown
    parameter or a combined rule inside a combined rule is refused in one line."""
    from gpal.config.settings import SettingsError, check_stopping_section
    from gpal.stopping.base import RULES as REGISTERED
    from gpal.stopping.base import register_rule

    def section(**rules: object) -> dict:
        return {
            "stop": None,
            "rules": rules,
            "evaluation": {"strategies": ["gpal"], "candidates": {}},
        }

    check_stopping_section(section(mean_change={"threshold": 0.02, "window": 3}))
    for bad, needle in (
        (section(mean_change={"threshold": -1.0}), "threshold"),
        (section(mean_change={"window": 2.5}), "window"),
        (section(mean_change={"span": 3}), "span"),
        (section(all_of={"rules": ["mean_change", "all_of"]}), "all_of"),
    ):
        with pytest.raises(SettingsError, match=needle) as err:
            check_stopping_section(bad)
        assert "\n" not in str(err.value)

    @register_rule("test_schema_rule")
    @dataclasses.dataclass(frozen=True)
    class SchemaRule:
        """A rule registered by this test only."""

        level: float = 0.5
        needs: ClassVar[tuple[str, ...]] = ("y_obs",)

        def stop_flags(self, trace: TruthFreeTrace) -> np.ndarray:
            return np.zeros(len(trace), dtype=bool)

    try:
        ok = section(test_schema_rule={"level": 0.2})
        ok["stop"] = "test_schema_rule"
        ok["evaluation"]["candidates"] = {"test_schema_rule": {"level": [0.1, 0.2]}}
        check_stopping_section(ok)
        with pytest.raises(SettingsError, match="level"):
            check_stopping_section(section(test_schema_rule={"level": 0}))
    finally:
        del REGISTERED["test_schema_rule"]
    with pytest.raises(SettingsError, match="test_schema_rule"):
        check_stopping_section(ok)


def test_rules_are_frozen_dataclasses_with_documented_defaults() -> None:
    for name, info in RULES.items():
        rule = make_rule(name)
        assert dataclasses.is_dataclass(rule) and info.doc.strip(), name
        assert type(rule).name == name
    assert stopping.make_rule is make_rule
