"""The follow-up study's section: its metrics view, its findings' checks and causes."""

from __future__ import annotations

from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pytest
from test_pipeline import job_counts
from workflow_runs import copy_workflow, snakemake

from gpal.database.build import build_database
from gpal.studies.causes import CAUSES, DEFINITION, DESIGN, SPREAD
from gpal.studies.followup.claims import (
    CONVENTIONAL,
    FINDINGS,
    METRICS,
    NORMALIZED,
    POLICIES,
    extreme,
    label,
    ratio_to_conventional,
)
from gpal.studies.followup.report import FINDING_COLUMNS, evaluate
from gpal.studies.verdicts import NOT, NOT_RUN, PARTLY, REPRODUCED, Results
from gpal.traces.storage import write_surface, write_trace
from gpal.trial.simulate import TrialConfig, run_trial


def _results(means: dict[tuple[str, str], dict[str, float]], spread: float = 0.01) -> Results:
    """Five trials per policy on one surface, each metric around the given mean (default
    1.0), spread evenly by ``spread`` x the mean."""
    rows = []
    for config in POLICIES:
        for seed, offset in enumerate(np.linspace(-2, 2, 5)):
            values = {m: means.get(config, {}).get(m, 1.0) for m in METRICS}
            values = {m: v * (1 + spread * offset) for m, v in values.items()}
            rows.append({"surface": "s", "strategy": config[0], "horizon": config[1],
                         "seed": seed, **values})  # fmt: skip
    return Results(pd.DataFrame(rows), label)


TWO, ONE = ("gpal_jump", "2"), ("gpal_jump", "1")


def test_best_of_all_policies_is_checked_on_means() -> None:
    assert extreme(TWO, "e_dc", lowest=True)(_results({TWO: {"e_dc": 0.5}})).verdict == REPRODUCED
    outcome = extreme(TWO, "e_dc", lowest=True)(_results({ONE: {"e_dc": 0.5}}))
    assert outcome.verdict == NOT and "lowest 1 dx (0.5)" in outcome.ours


def test_a_best_horizon_the_scripts_disk_explains_has_cause_design() -> None:
    """The scripts' 2 dx disk (radius sqrt 2) reaches our 1 dx square (D15)."""
    claim = next(c for c in FINDINGS if c.text == "best e_dc: 2 dx")
    table = evaluate(_results({ONE: {"e_dc": 0.5}}))
    row = table[table.finding == claim.text].iloc[0]
    assert (row.verdict, row.cause) == (NOT, DESIGN) and "D15" in row.evidence


def test_a_distance_finding_met_with_squared_steps_has_cause_definition() -> None:
    claim = next(c for c in FINDINGS if c.text == "best d_c: 2 dx")
    results = _results({ONE: {"d_c": 0.5}, TWO: {"d_c_sq": 0.2}})
    assert claim.check(results).verdict == NOT
    row = evaluate(results).set_index("finding").loc[claim.text]
    assert row.cause == DEFINITION and "D4" in row.evidence


def test_the_authors_scripts_decide_whose_miss_it_is() -> None:
    """A miss the scripts share is *reference*; one they avoid, under our definitions or
    their squared steps (D4), is *gpal differs*, its evidence keeping gpal's own cause."""
    from gpal.studies.causes import GPAL_DIFFERS, REFERENCE

    claim = next(c for c in FINDINGS if c.text == "best d_c: 2 dx")
    ours = _results({ONE: {"d_c": 0.5, "d_c_sq": 0.5}})  # gpal misses under both
    shared = evaluate(ours, _results({ONE: {"d_c": 0.5, "d_c_sq": 0.5}})).set_index("finding")
    assert shared.loc[claim.text, "cause"] == REFERENCE
    assert (
        "missed under D4" in shared.loc[claim.text, "authors"] + shared.loc[claim.text, "evidence"]
    )
    squared = _results({ONE: {"d_c": 0.5}, TWO: {"d_c_sq": 0.2}})  # theirs, with D4 only
    theirs = evaluate(ours, squared).set_index("finding").loc[claim.text]
    assert theirs.cause == GPAL_DIFFERS and "(reproduced)" in theirs.authors
    assert "on gpal's trials as run: design" in theirs.evidence  # D15 explains gpal's miss


def test_a_miss_both_implementations_reproduce_under_one_definition_is_definition() -> None:
    """gpal misses under its own definitions and holds under the squared steps (D4); the
    scripts hold only under D4 too: the same definition explains both, so it is not
    *gpal differs* (which would compare their D4 with our Euclidean steps)."""
    from gpal.studies.causes import GPAL_DIFFERS

    claim = next(c for c in FINDINGS if c.text == "best d_c: 2 dx")
    ours = _results({ONE: {"d_c": 0.5}, TWO: {"d_c_sq": 0.2}})
    row = evaluate(ours, _results({ONE: {"d_c": 0.5}, TWO: {"d_c_sq": 0.2}}))
    row = row.set_index("finding").loc[claim.text]
    assert claim.check(ours).verdict == NOT
    assert row.cause == DEFINITION != GPAL_DIFFERS
    assert row.evidence.startswith("both implementations reproduce it under D4")


def test_a_finding_whose_rivals_the_scripts_did_not_run_is_not_checked_on_theirs() -> None:
    """Best d_c among every policy, on scripts' trials lacking the 1 dx policy that wins
    on gpal's: their cell says so instead of a verdict over fewer rivals; a finding
    that needs only what they ran is still checked on theirs."""
    from gpal.studies.verdicts import NEEDS_OTHERS

    ours = _results({ONE: {"d_c": 0.5}})
    theirs = _results({ONE: {"d_c": 0.5}})
    theirs = Results(theirs.trials[theirs.trials.horizon != "1"], label)
    table = evaluate(ours, theirs).set_index("finding")
    assert table.loc["best d_c: 2 dx", "authors"] == "not run"
    assert table.loc["best d_c: 2 dx", "cause"] not in ("reference", "gpal differs")
    assert NEEDS_OTHERS.reason.startswith("the claim compares configurations")
    assert (table.authors != "not run").any()


def test_a_finding_lost_by_less_than_the_spread_has_cause_spread() -> None:
    claim = next(c for c in FINDINGS if c.text == "worst d_c: conventional")
    results = _results({CONVENTIONAL: {"d_c": 3.0}, NORMALIZED: {"d_c": 3.05}}, spread=0.1)
    row = evaluate(results).set_index("finding").loc[claim.text]
    assert claim.check(results).verdict == NOT
    assert row.cause == SPREAD and "meets the paper's [-inf, 0]" in row.evidence


def test_similar_and_magnitude_readings() -> None:
    similar = ratio_to_conventional([TWO], "e_c", 0.25, two_sided=True)
    assert similar(_results({TWO: {"e_c": 1.2}})).verdict == REPRODUCED
    assert similar(_results({TWO: {"e_c": 1.3}})).verdict == NOT
    magnitude = ratio_to_conventional([TWO, ONE], "d_c", 0.1, two_sided=False)
    outcome = magnitude(_results({TWO: {"d_c": 0.05}, ONE: {"d_c": 0.5}}))
    assert outcome.verdict == PARTLY and "1 of 2 conditions hold" in outcome.reason


def test_every_finding_has_a_verdict_and_every_miss_a_cause() -> None:
    table = evaluate(_results({}, spread=0.2))
    assert len(table) == len(FINDINGS)
    missed = table[table.verdict.isin([PARTLY, NOT])]
    assert (missed.cause != "").all() and (missed.evidence.str.len() > 20).all()


# --- the view the section reads ---------------------------------------------------------


@pytest.fixture(scope="module")
def database(tmp_path_factory: pytest.TempPathFactory, make_surface) -> Path:
    """Two short gpal_jump trials with a fixed budget of 40 samples on a 7 x 7 bowl."""
    from conftest import CHEAP_FIT

    root = tmp_path_factory.mktemp("followup_db")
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


def test_followup_metrics_follow_the_followups_definitions(database: Path) -> None:
    with duckdb.connect(str(database), read_only=True) as con:
        traces = con.execute("SELECT * FROM traces ORDER BY seed, step").df()
        view = con.execute("SELECT * FROM followup_metrics ORDER BY seed").df()
        budgets = con.execute("SELECT seed, budget FROM trials ORDER BY seed").df()
    assert budgets.budget.tolist() == [40, 40]
    assert len(view) == 2
    for row in view.itertuples():
        trace = traces[traces.seed == row.seed].reset_index(drop=True)
        models = trace[trace.rmse_true.notna()]
        e0, ef = models.rmse_true.iloc[0], models.rmse_true.iloc[-1]
        e_c = ef + 0.02 * (e0 - ef)
        at = int((models.rmse_true - e_c).abs().idxmin())  # first on ties
        truth = 2.0  # the range of x1^2 + x2^2 on [-1, 1]^2
        assert row.e_c == pytest.approx(e_c) and row.e_n == pytest.approx(e_c / truth)
        assert row.i_c == pytest.approx((at + 1) / 40)
        assert row.d_c == pytest.approx(trace.distance_cum[at] / 2.0)  # side x_max - x_min = 2
        assert row.d_c_sq == pytest.approx((trace.distance**2).cumsum()[at] / 2.0)
        assert row.e_dc == pytest.approx(row.e_n * row.d_c)
        assert row.e_ic == pytest.approx(row.e_n * row.i_c)


# --- the section built by the pipeline ---------------------------------------------------

FOLLOWUP = "workflow/config_followup.yaml"
FOLLOWUP_TINY = "tests/config/followup_tiny.yaml"


@pytest.mark.pipeline
def test_followup_config_asks_for_the_followups_design(tmp_path: Path) -> None:
    """3 surfaces x 10 seeds x (7 gpal_jump horizons + gpal_norm), in results/followup/."""
    workdir = copy_workflow(tmp_path / "run")
    out = snakemake(workdir, "-n", configfile=FOLLOWUP).stdout
    trials = {r: n for r, n in job_counts(out).items() if r.startswith("trial_")}
    assert trials == {"trial_gpal_jump": 3 * 10 * 7, "trial_gpal_norm": 3 * 10}
    assert "results/followup/followup.md" in out and "results/gpal.duckdb" not in out


@pytest.fixture(scope="module")
def followup_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`snakemake -j2` of the tiny follow-up variant (2 surfaces, 3 + 1 policies, 2 seeds)."""
    workdir = copy_workflow(tmp_path_factory.mktemp("followup_tiny"))
    snakemake(workdir, "-j2", "--configfile", FOLLOWUP, FOLLOWUP_TINY, configfile=None)
    return workdir


@pytest.mark.pipeline
def test_tiny_followup_run_builds_the_section_in_its_own_folder(followup_run: Path) -> None:
    results = followup_run / "results"
    assert [p.name for p in results.iterdir()] == ["followup_tiny"]  # nothing of any study
    folder = results / "followup_tiny"
    text = (folder / "followup.md").read_text()
    assert "## Stated findings" in text
    with duckdb.connect(str(folder / "gpal.duckdb"), read_only=True) as con:
        view = con.execute("SELECT * FROM followup_metrics").df()
        budgets = con.execute("SELECT DISTINCT budget FROM trials").fetchall()
        samples = con.execute("SELECT DISTINCT samples_total FROM metrics").fetchall()
    assert budgets == [(14,)] and samples == [(14,)]  # surface_budgets reached every trial
    assert len(view) == 2 * 4 * 2 and set(view.strategy) == {"gpal_jump", "gpal_norm"}
    policies = ["distance-constrained 1 dx", "distance-constrained 2 dx", "conventional",
                "distance-normalized"]  # fmt: skip
    for surface in ("parabola_uniform", "lunar_6km_uniform"):
        section = text.split(f"## Means per policy: {surface}", 1)[1].split("\n## ", 1)[0]
        assert [p for p in policies if f"| {p} " in section] == policies, section
        figure = f"figures/{surface}_followup_curves.png"
        assert figure in section and (folder / figure).stat().st_size > 0
    findings = pd.read_csv(folder / "followup.csv", keep_default_na=False)
    assert list(findings.columns) == FINDING_COLUMNS
    assert findings.finding.tolist() == [c.text for c in FINDINGS]
    assert set(findings.verdict) <= {REPRODUCED, PARTLY, NOT, NOT_RUN}
    missed = findings[findings.verdict.isin([PARTLY, NOT])]
    assert set(missed.cause) <= set(CAUSES) and (missed.evidence != "").all()
    headline = (folder / "followup_headline.txt").read_text().splitlines()
    checkable = int((findings.verdict != NOT_RUN).sum())  # 7 and 10 dx are not in this run
    assert checkable == len(findings) - 2
    assert headline[0].startswith(f"Follow-up study (arXiv 2411.00137): of {checkable} ")
    assert (folder / "followup.html").read_text().count("<img") == 2
