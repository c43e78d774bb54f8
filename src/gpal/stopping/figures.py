"""The figures of a stopping evaluation (:mod:`gpal.stopping.evaluation`), per rule: on the
held-out trials of the evaluated strategies, the goal's conditions and whether all hold;
per surface and strategy, the same figures for every held-out trial.
"""

from __future__ import annotations

from collections.abc import Mapping

import pandas as pd

from gpal.stopping.evaluation import (
    GOAL_EXCESS,
    GOAL_FALSE_STOPS,
    GOAL_WITHIN_SHARE,
    HELD_OUT,
    Evaluation,
)


def _median(values: pd.Series) -> float | None:
    values = pd.to_numeric(values, errors="coerce").dropna()
    return float(values.median()) if len(values) else None


def _quantile(values: pd.Series, q: float) -> float | None:
    values = pd.to_numeric(values, errors="coerce").dropna()
    return float(values.quantile(q)) if len(values) else None


def summarise(outcomes: pd.DataFrame) -> dict[str, object]:
    """The report's figures for a set of (rule, trial) outcomes of one rule."""
    done = outcomes[outcomes.evaluable.astype(bool)]
    converged = done[done.converged.astype(bool)]
    within = converged.within.astype(bool).mean() if len(converged) else None
    excess = _median(converged.excess)
    false = done.false_stop.astype(bool).mean() if len(done) else None
    return {
        "trials": len(outcomes),
        "evaluated": len(done),
        "converged": len(converged),
        "stopped": float(done.stopped.astype(bool).mean()) if len(done) else None,
        "lag_median": _median(converged.lag),
        "lag_q25": _quantile(converged.lag, 0.25),
        "lag_q75": _quantile(converged.lag, 0.75),
        "within_20pct": None if within is None else float(within),
        "excess_median_pct": None if excess is None else 100 * excess,
        "samples_saved_median_pct": None if not len(done) else 100 * _median(done.samples_saved),
        "distance_saved_median_pct": None if not len(done) else 100 * _median(done.distance_saved),
        "false_stops": None if false is None else float(false),
        "meets_goal": float(done.meets.astype(bool).mean()) if len(done) else None,
    }


def goal_reached(summary: Mapping[str, object]) -> bool:
    """The goal's three conditions on one summary (all must hold, none may be missing)."""
    within, excess, false = (
        summary["within_20pct"],
        summary["excess_median_pct"],
        summary["false_stops"],
    )
    if within is None or excess is None or false is None:
        return False
    return (
        within >= GOAL_WITHIN_SHARE  # type: ignore[operator]
        and excess <= 100 * GOAL_EXCESS  # type: ignore[operator]
        and false <= GOAL_FALSE_STOPS  # type: ignore[operator]
    )


def goal_table(evaluation: Evaluation) -> pd.DataFrame:
    """Per rule, on the held-out trials of the evaluated strategies: the goal's figures."""
    frame = evaluation.outcomes
    held = frame[(frame.half == HELD_OUT) & frame.strategy.isin(evaluation.strategies)]
    rows = []
    for chosen in evaluation.chosen.itertuples():
        summary = summarise(held[held.rule == chosen.rule])
        rows.append(
            {"rule": chosen.rule, **summary, "goal_reached": goal_reached(summary),
             "parameters": chosen.parameters}
        )  # fmt: skip
    return pd.DataFrame(rows)


def surface_table(evaluation: Evaluation) -> pd.DataFrame:
    """Per rule, surface and strategy, on the held-out seeds: the report's figures."""
    frame = evaluation.outcomes
    held = frame[frame.half == HELD_OUT]
    rows = [
        {"rule": rule, "surface": surface, "strategy": strategy, **summarise(group)}
        for (rule, surface, strategy), group in held.groupby(["rule", "surface", "strategy"])
    ]
    return pd.DataFrame(rows)
