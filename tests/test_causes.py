"""Causes of missed claims: the bootstrap interval, the order of causes, the re-checks under
other definitions and designs, and the SQL columns those re-checks read."""

from __future__ import annotations

from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pytest
import scipy.stats

from gpal.database.build import build_database
from gpal.studies.causes import (
    DEFINITION,
    DESIGN,
    MIN_DISTINCT,
    SPREAD,
    UNEXPLAINED,
    Finding,
    Statistic,
    bootstrap_interval,
    find_cause,
    of_summaries,
)
from gpal.studies.paper.values import script_definitions
from gpal.studies.verdicts import (
    NOT,
    Claim,
    Design,
    Results,
    explain,
    in_range,
    lowest,
    reference_line,
)
from gpal.traces.storage import write_surface, write_trace
from gpal.trial.simulate import TrialConfig, run_trial


def _median(values: np.ndarray, low: float, high: float) -> Statistic:
    return Statistic("median", (values,), of_summaries(lambda m: m[0], "median"), low, high)


def test_bootstrap_interval_is_scipys_percentile_interval_and_repeatable() -> None:
    values = np.array([3.0, 5.0, 8.0, 9.0, 12.0, 20.0])
    interval = bootstrap_interval(_median(values, 0, 1))
    assert interval == bootstrap_interval(_median(values, 0, 1))  # seeded
    expected = scipy.stats.bootstrap(
        (values,), np.median, method="percentile", rng=np.random.default_rng(20240101)
    ).confidence_interval
    assert interval == pytest.approx((expected.low, expected.high))
    assert interval[0] <= np.median(values) <= interval[1]


def test_spread_cannot_be_claimed_from_fewer_than_three_distinct_values() -> None:
    reason = bootstrap_interval(_median(np.array([1.0, 1.0, 2.0, 2.0, 1.0, 2.0]), 0, 9))
    assert isinstance(reason, str) and f"fewer than {MIN_DISTINCT} distinct values" in reason


def test_causes_are_tried_in_order_and_unexplained_lists_what_was_checked() -> None:
    wide = _median(np.array([1.0, 4.0, 6.0, 9.0, 12.0, 15.0]), 10.0, 11.0)  # meets 10-11
    yes, no = Finding("D4", "0.5", True), Finding("D2", "0.7", False)
    assert find_cause([yes], [Finding("D2", "1", True)], wide).kind == DEFINITION
    assert find_cause([no], [Finding("D2", "1", True)], wide).kind == DESIGN
    cause = find_cause([no], [no], wide)
    assert cause.kind == SPREAD and "meets the paper's [10, 11]" in cause.evidence
    far = _median(np.array([1.0, 1.1, 1.2, 1.3, 1.4, 1.5]), 10.0, 11.0)
    cause = find_cause([no, no], [no], far, "data: the crop is the paper's")
    assert cause.kind == UNEXPLAINED
    for needle in ("2 published-definition", "D2: 0.7", "misses the paper's", "crop"):
        assert needle in cause.evidence


def _trials(**columns: list[object]) -> Results:
    n = len(next(iter(columns.values())))
    keys = {"surface": ["s"] * n, "strategy": ["a"] * n, "horizon": ["1"] * n}
    return Results(pd.DataFrame({**keys, "seed": range(n), **columns}))


def test_a_claim_reproduced_under_the_scripts_definition_has_cause_definition() -> None:
    r = _trials(
        converged=[True] * 6,
        samples_to_converge=[40.0, 42, 44, 46, 48, 50],
        compat_samples=[60.0, 62, 64, 66, 68, 70],
    )
    claim = Claim(
        "s",
        "needs 60-70 samples",
        "60-70",
        in_range("s", ("a", "1"), "samples_to_converge", 60, 70),
    )
    assert claim.check(r).verdict == NOT
    cause = explain(claim, r, [("D10", {"samples_to_converge": "compat_samples"})])
    assert cause.kind == DEFINITION and "under D10" in cause.evidence


def test_a_noisy_claim_reproduced_on_the_noiseless_twin_has_cause_design() -> None:
    trials = pd.concat(
        [
            _trials(converged=[True] * 3, rmse_at_converge=[0.30, 0.31, 0.32]).trials,
            _trials(converged=[True] * 3, rmse_at_converge=[0.01, 0.02, 0.015]).trials.assign(
                surface="clean"
            ),
        ]
    )
    r = Results(trials)
    claim = Claim(
        "s", "RMSE 0.01-0.02", "x", in_range("s", ("a", "1"), "rmse_at_converge", 0.01, 0.02)
    )
    twin = Design("D2 twin", transform=lambda results: results.with_twin("s", "clean"))
    cause = explain(claim, r, [], [twin])
    assert claim.check(r).verdict == NOT
    assert cause.kind == DESIGN and cause.evidence.startswith("D2 twin: 0.015")
    assert set(r.trials.surface) == {"s", "clean"}  # the re-check changed a copy


def test_a_comparison_lost_within_the_spread_has_cause_spread() -> None:
    base = _trials(converged=[True] * 6, distance_to_converge=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    rival = base.trials.assign(strategy="b", distance_to_converge=[1.5, 2.5, 2.8, 3.2, 4.0, 4.4])
    r = Results(pd.concat([base.trials, rival]))
    claim = Claim(
        "s",
        "a travels less than b",
        "a < b",
        lowest("s", ("a", "1"), "distance_to_converge", [("b", "1")]),
    )
    assert claim.check(r).verdict == NOT  # median 3.5 vs 3.0
    cause = explain(claim, r, [])
    assert cause.kind == SPREAD and "minus the lowest rival median" in cause.evidence


def test_lowest_counts_a_tie_in_the_last_bits_as_a_tie() -> None:
    """One path's distance summed in another order differs by 2e-16 (the scripts' NN and
    local, one policy): that is not "lower", while a real difference still is."""
    base = _trials(converged=[True] * 3, distance_to_converge=[1.54, 1.81, 2.45])
    same = base.trials.assign(strategy="b", distance_to_converge=[1.54, 1.8100000000000003, 2.45])
    check = lowest("s", ("a", "1"), "distance_to_converge", [("b", "1")])
    tie = check(Results(pd.concat([base.trials, same])))
    assert tie.verdict == NOT and "not lower than b 1" in tie.reason
    longer = same.assign(distance_to_converge=[1.54, 1.82, 2.45])
    assert check(Results(pd.concat([base.trials, longer]))).verdict == "reproduced"


def test_a_miss_gpal_meets_with_the_scripts_choice_is_a_departure() -> None:
    """The scripts reproduce a claim and gpal does not; re-checked on the trials of gpal's
    run with the scripts' choice (here: another configuration's trials stand in), it holds
    (*departure*) or still misses (*gpal differs*, the re-check in its evidence)."""
    from gpal.studies.paper.values import with_choice
    from gpal.studies.verdicts import Choice, authors_outcome, verdict_row

    def swap(gpal: Results, choices: Results) -> Results:
        return Results(choices.trials.assign(strategy="a"))

    ours = _trials(converged=[True] * 3, samples_to_converge=[80.0, 90, 100])
    theirs = _trials(converged=[True] * 3, samples_to_converge=[40.0, 45, 50])
    claim = Claim(
        "s",
        "a needs 30-60",
        "30-60",
        in_range("s", ("a", "1"), "samples_to_converge", 30, 60),
        choice=Choice("D99 (the scripts' choice)", swap),
    )
    cases = {"departure": [40.0, 50, 55], "gpal differs": [70.0, 75, 80]}
    for cause, chosen in cases.items():
        choices = _trials(converged=[True] * 3, samples_to_converge=chosen)
        authors = with_choice(claim, authors_outcome(claim, theirs, ours, []), ours, choices, {})
        row = verdict_row(claim.check(ours), lambda: explain(claim, ours, []), authors)
        assert row["cause"] == cause
        assert "with the scripts' choice, D99 (the scripts' choice): gpal" in row["evidence"]


def test_the_reference_line_counts_a_definition_miss_only_where_the_scripts_ran() -> None:
    """A *definition* cause on a claim the scripts were not run on is an unchecked one,
    not one both implementations reproduce under the scripts' definitions."""
    missed = pd.DataFrame(
        {
            "cause": [
                "reference",
                DEFINITION,
                DEFINITION,
                "departure",
                "gpal differs",
                UNEXPLAINED,
            ],
            "authors": [
                "1 (not)",
                "2 (reproduced)",
                "not run",
                "3 (reproduced)",
                "4 (reproduced)",
                "not run",
            ],
        }
    )
    line = reference_line(missed, 12)
    assert "run here (12 trials), miss 1 of the 6 as gpal does" in line
    assert "both reproduce 1 under the scripts' definitions" in line
    assert "gpal alone misses 2: documented departures 1" in line and ", open 1" in line
    assert "; 2 compare configurations" in line


def test_script_definitions_cover_every_combination_simplest_first() -> None:
    variants = dict(script_definitions())
    labels = list(variants)
    assert len(labels) == 7 and [label.split(" ")[0] for label in labels[:3]] == ["D3", "D4", "D10"]
    d4, d10 = variants[labels[1]], variants[labels[2]]
    assert d4["distance_to_converge"] == "distance_sq_at_converge"  # squared steps, OUR index
    assert "samples_to_converge" not in d4 and "converged" not in d4
    assert d10["distance_to_converge"] == "compat_distance_euclid"  # our distance, THEIR index
    assert d10["samples_to_converge"] == "compat_samples" and d10["converged"] == "compat_converged"
    every = variants[labels[-1]]
    assert (every["distance_to_converge"], every["rmse_at_converge"]) == (
        "compat_distance",
        "compat_rmse",
    )


# --- the SQL the re-checks read -------------------------------------------------------


@pytest.fixture(scope="module")
def database(tmp_path_factory: pytest.TempPathFactory, make_surface) -> Path:
    """Two short gpal_jump trials (long enough to settle) on a 7 x 7 noisy bowl."""
    from conftest import CHEAP_FIT

    root = tmp_path_factory.mktemp("causes_db")
    surface = make_surface(7)
    write_surface(surface, root / "tiny.parquet")
    traces = []
    for seed in (1, 2):
        config = TrialConfig(
            "tiny", "gpal_jump", "2", seed=seed, n0=3, budget_samples=40, fit=CHEAP_FIT
        )
        trace = run_trial(surface, config)
        path = root / f"seed={seed}.parquet"
        write_trace(trace, path, {**config.as_dict(), "surface_info": surface.describe()})
        traces.append(path)
    build_database(traces, [root / "tiny.parquet"], root / "gpal.duckdb", min_settled=3)
    return root / "gpal.duckdb"


def test_compat_columns_at_our_index_and_at_the_scripts_index(database: Path) -> None:
    with duckdb.connect(str(database), read_only=True) as con:
        traces = con.execute("SELECT * FROM traces ORDER BY seed, step").df()
        rows = con.execute(
            "SELECT * FROM metrics JOIN compat_metrics USING (surface, strategy, horizon, seed)"
        ).df()
    checked = 0
    for row in rows.itertuples():
        trace = traces[traces.seed == row.seed].reset_index(drop=True)
        squared = (trace.distance**2).cumsum()
        if row.converged:
            at = int(row.samples_to_converge) - 1
            assert row.distance_sq_at_converge == pytest.approx(squared[at])
            assert row.rmse_unvisited_at_converge == pytest.approx(trace.rmse_unvisited[at])
            checked += 1
        if not pd.isna(row.compat_samples):
            at = int(row.compat_samples) - 1
            assert row.compat_distance == pytest.approx(squared[at])  # unchanged definition
            assert row.compat_distance_euclid == pytest.approx(trace.distance_cum[at])
            assert row.compat_rmse_true == pytest.approx(trace.rmse_true[at])
            assert row.compat_fraction == pytest.approx((at + 1) / 49)
            checked += 1
    assert checked >= 2
