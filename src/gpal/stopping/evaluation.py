"""Every stopping rule on every trace of a run, judged against the truth-based convergence.

No trial is run: the rules read the stored traces (their truth-free columns only, as a
:class:`~gpal.stopping.TruthFreeTrace`), and each stop is compared with the trial's
truth-based convergence from the ``metrics`` table. A rule *stops* a trial when it fires
before the trial's last sample (a flag at the last sample saves nothing).

Per trial and rule: the stop sample against the convergence sample (the lag), the true
RMSE at the stop against the RMSE at convergence (the excess), the samples and distance
saved against the full trace, and whether the stop is *false*: before the convergence
sample, or at all in a trial that never converged. A trial *meets the goal* when it
converged and the rule stops within :data:`GOAL_LAG` of its convergence sample, not
before it, with an excess of at most :data:`GOAL_EXCESS`; or when it never converged and
the rule does not stop.

Fair evaluation: the seeds of the evaluated strategies are sorted and split by rank,
even ranks (1st, 3rd, ...) *choose* each rule's parameters, odd ranks are *held out*;
the parameters chosen maximise the share of choosing trials that meet the goal, and
everything reported is measured on the held-out trials only. The trials of the other
strategies choose nothing, so all of them are reported.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import duckdb
import numpy as np
import pandas as pd

from gpal.stopping import (
    RULES,
    SIGNAL_COLUMNS,
    StoppingRule,
    TruthFreeTrace,
    first_stop,
    make_rule,
)

#: The goal, as the fractions it is stated in: a stop within 20 % of the convergence
#: sample in at least 80 % of converged trials, a median excess true RMSE of at most
#: 10 %, false stops in at most 10 % of trials.
GOAL_LAG, GOAL_WITHIN_SHARE, GOAL_EXCESS, GOAL_FALSE_STOPS = 0.20, 0.80, 0.10, 0.10
CHOOSE, HELD_OUT = "choose", "held-out"


@dataclass(frozen=True)
class Trial:
    """One trial as the evaluation needs it: its signals (all a rule sees) and, apart,
    the truth-based facts the stop is judged against."""

    keys: tuple[str, str, str, int]  # surface, strategy, horizon, seed
    signals: TruthFreeTrace
    samples: np.ndarray  # samples taken after each row (step + 1)
    rmse_true: np.ndarray
    distance_cum: np.ndarray
    converged: bool
    converge_samples: int | None
    rmse_at_converge: float | None


def load_trials(con: duckdb.DuckDBPyConnection) -> list[Trial]:
    """Every trial of the database with its traces' signal columns and its metrics."""
    present = {row[0] for row in con.execute("DESCRIBE traces").fetchall()}
    signals = [name for name in SIGNAL_COLUMNS if name in present]
    keys = ["surface", "strategy", "horizon", "seed"]
    rows = con.execute(
        f"SELECT {', '.join(keys)}, {', '.join(signals)}, rmse_true FROM traces "
        "ORDER BY surface, strategy, horizon, seed, step"
    ).df()
    metrics = con.execute(
        "SELECT surface, strategy, CAST(horizon AS VARCHAR) AS horizon, seed, converged, "
        "samples_to_converge, rmse_at_converge FROM metrics"
    ).df()
    facts = {(m.surface, m.strategy, m.horizon, int(m.seed)): m for m in metrics.itertuples()}
    rows["horizon"] = rows["horizon"].astype(str)
    trials = []
    for key, frame in rows.groupby(keys, sort=True, observed=True):
        surface, strategy, horizon, seed = key
        fact = facts[(surface, strategy, horizon, int(seed))]
        converged = bool(fact.converged)
        trials.append(
            Trial(
                keys=(surface, strategy, horizon, int(seed)),
                signals=TruthFreeTrace.from_frame(frame[signals]),
                samples=frame["step"].to_numpy(np.int64) + 1,
                rmse_true=frame["rmse_true"].to_numpy(np.float64),
                distance_cum=frame["distance_cum"].to_numpy(np.float64),
                converged=converged,
                converge_samples=int(fact.samples_to_converge) if converged else None,
                rmse_at_converge=float(fact.rmse_at_converge) if converged else None,
            )
        )
    return trials


def split_seeds(seeds: Sequence[int]) -> dict[int, str]:
    """Each seed's half: sorted, even ranks :data:`CHOOSE`, odd ranks :data:`HELD_OUT`."""
    return {
        seed: CHOOSE if rank % 2 == 0 else HELD_OUT for rank, seed in enumerate(sorted(set(seeds)))
    }


def outcome(trial: Trial, stop_row: int | None) -> dict[str, object]:
    """How one stop (row index, None = never) fares against the trial's convergence."""
    last = len(trial.samples) - 1
    stopped = stop_row is not None and stop_row < last
    row = stop_row if stopped else last
    stop_samples = int(trial.samples[row])
    total = int(trial.samples[last])
    distance_total = float(trial.distance_cum[last])
    result: dict[str, object] = {
        "stopped": stopped,
        "stop_samples": stop_samples,
        "samples_saved": (total - stop_samples) / total,
        "distance_saved": (
            (distance_total - float(trial.distance_cum[row])) / distance_total
            if distance_total > 0
            else 0.0
        ),
        "lag": None,
        "lag_fraction": None,
        "excess": None,
        "within": None,
    }
    if trial.converged:
        assert trial.converge_samples is not None and trial.rmse_at_converge is not None
        lag = stop_samples - trial.converge_samples
        excess = float(trial.rmse_true[row]) / trial.rmse_at_converge - 1.0
        within = abs(lag) <= GOAL_LAG * trial.converge_samples
        false = stopped and lag < 0
        meets = within and not false and excess <= GOAL_EXCESS
        lag_fraction = lag / trial.converge_samples
        result |= {"lag": lag, "lag_fraction": lag_fraction, "excess": excess, "within": within}
    else:
        false, meets = stopped, not stopped
    return result | {"false_stop": false, "meets": meets}


class _Cached:
    """A rule whose flags are remembered per trace: a combined rule's members are the
    same for many combinations of parameters, so each is computed once per trace."""

    def __init__(self, rule: StoppingRule) -> None:
        self.rule = rule
        self.needs = rule.needs
        self._flags: dict[int, np.ndarray] = {}

    def stop_flags(self, trace: TruthFreeTrace) -> np.ndarray:
        key = id(trace)
        if key not in self._flags:
            self._flags[key] = self.rule.stop_flags(trace)
        return self._flags[key]


def cached_builder() -> Callable[..., StoppingRule]:
    """A rule builder for combined rules' members that reuses (and caches) each member."""
    made: dict[str, _Cached] = {}

    def build(name: str, settings: Mapping[str, Mapping[str, object]]) -> StoppingRule:
        key = json.dumps([name, settings.get(name, {})], sort_keys=True)
        if key not in made:
            made[key] = _Cached(make_rule(name, settings))
        return made[key]  # type: ignore[return-value]

    return build


def members_of(rule: str, base: Mapping[str, Mapping[str, object]]) -> tuple[str, ...]:
    """The rules a combined rule is made of (none for a simple rule)."""
    return tuple(getattr(make_rule(rule, base), "rules", ()))


def candidate_settings(
    rule: str,
    grids: Mapping[str, Mapping[str, Sequence[object]]],
    base: Mapping[str, Mapping[str, object]],
) -> list[dict[str, dict[str, object]]]:
    """Every parameter setting to try for ``rule``, over the configured ``base``: the
    product of its candidate values (config order); a combined rule without candidates
    of its own tries the product of its members' settings."""
    members = members_of(rule, base)
    if members and not grids.get(rule):
        per_member = [candidate_settings(m, grids, base) for m in members]
        combos = itertools.product(*per_member)
        return [
            {**base, **{m: part[m] for m, part in zip(members, combo, strict=True)}}
            for combo in combos
        ]
    grid = dict(grids.get(rule, {}))
    names = list(grid)
    return [
        {**base, rule: {**base.get(rule, {}), **dict(zip(names, values, strict=True))}}
        for values in itertools.product(*(grid[n] for n in names))
    ]


def evaluable(rule: StoppingRule, trial: Trial) -> bool:
    """Whether the trial's trace records every signal the rule reads."""
    return all(trial.signals.recorded(name) for name in rule.needs)


def stops(rule: StoppingRule, trials: Sequence[Trial]) -> list[dict[str, object]]:
    """The outcome of ``rule`` on each trial that records its signals."""
    return [
        outcome(trial, first_stop(rule.stop_flags(trial.signals)))
        for trial in trials
        if evaluable(rule, trial)
    ]


def _score(outcomes: Sequence[Mapping[str, object]]) -> tuple[float, float]:
    """(share meeting the goal, minus the false-stop share): higher is better."""
    if not outcomes:
        return (-1.0, -1.0)
    meets = np.mean([bool(o["meets"]) for o in outcomes])
    false = np.mean([bool(o["false_stop"]) for o in outcomes])
    return (float(meets), -float(false))


def choose(
    rule: str,
    settings: Sequence[Mapping[str, Mapping[str, object]]],
    trials: Sequence[Trial],
) -> tuple[dict[str, dict[str, object]], float, int]:
    """The setting of ``rule`` that meets the goal on the largest share of ``trials``
    (ties: fewer false stops, then the first in config order), that share, and how
    many trials it was measured on (0: no trial records the rule's signals; the setting
    is then the first, i.e. nothing was chosen)."""
    build = cached_builder()
    best: tuple[tuple[float, float], int, dict, int] | None = None
    for index, setting in enumerate(settings):
        candidate = make_rule(rule, setting, members=build)
        outcomes = stops(candidate, trials)
        score = _score(outcomes)
        if best is None or score > best[0]:
            best = (score, index, dict(setting), len(outcomes))
    assert best is not None
    return best[2], max(best[0][0], 0.0), best[3]


@dataclass(frozen=True)
class Evaluation:
    """What the report shows: per trial outcomes of each rule with its chosen settings,
    the settings, and the split."""

    outcomes: pd.DataFrame  # one row per (rule, trial)
    chosen: pd.DataFrame  # one row per rule
    split: dict[int, str]
    strategies: tuple[str, ...]


def evaluate(
    trials: Sequence[Trial],
    strategies: Sequence[str],
    grids: Mapping[str, Mapping[str, Sequence[object]]],
    base: Mapping[str, Mapping[str, object]] | None = None,
) -> Evaluation:
    """Choose every registered rule's parameters on the choosing half of the trials of
    ``strategies`` and apply each rule, so chosen, to every trial (both halves, every
    strategy). ``base`` are the configured parameters, which candidates override."""
    base = dict(base or {})
    chosen_trials = [t for t in trials if t.keys[1] in strategies]
    split = split_seeds([t.keys[3] for t in chosen_trials])
    choosing = [t for t in chosen_trials if split[t.keys[3]] == CHOOSE]
    rows, chosen = [], []
    for name in sorted(RULES):
        settings = candidate_settings(name, grids, base)
        setting, share, measured = choose(name, settings, choosing)
        if not measured:  # nothing to choose on: the configured parameters
            setting = {**base, name: dict(base.get(name, {}))}
        rule = make_rule(name, setting)
        parameters = {m: setting.get(m, {}) for m in (name, *members_of(name, setting))}
        chosen.append(
            {
                "rule": name,
                "parameters": json.dumps(parameters, sort_keys=True)
                + ("" if measured else " (configured: no choosing trial records its signals)"),
                "candidates": len(settings),
                "choosing_trials": measured,
                "choosing_share_meeting_goal": share if measured else None,
            }
        )
        for trial in trials:
            surface, strategy, horizon, seed = trial.keys
            base_row = {
                "rule": name,
                "surface": surface,
                "strategy": strategy,
                "horizon": horizon,
                "seed": seed,
                # nothing is chosen on other strategies' trials: all of them are reported
                "half": split[seed] if strategy in strategies else HELD_OUT,
                "converged": trial.converged,
                "converge_samples": trial.converge_samples,
                "evaluable": evaluable(rule, trial),
            }
            if base_row["evaluable"]:
                base_row |= outcome(trial, first_stop(rule.stop_flags(trial.signals)))
            rows.append(base_row)
    return Evaluation(pd.DataFrame(rows), pd.DataFrame(chosen), split, tuple(strategies))
