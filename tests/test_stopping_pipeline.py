"""`snakemake stopping` on the tiny config: the rules on every trace of a finished run."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest
import yaml
from test_pipeline import job_counts
from workflow_runs import REPO, TINY, TINY_RESULTS, copy_workflow, snakemake

from gpal.stopping import RULES

pytestmark = pytest.mark.pipeline


def test_the_stopping_target_reports_on_the_tiny_run(tiny_run: Path, tmp_path: Path) -> None:
    workdir = tmp_path / "run"
    shutil.copytree(tiny_run, workdir, symlinks=True)  # the shared run stays untouched
    done = snakemake(workdir, "-j1", "stopping")
    ran = job_counts(done.stdout + done.stderr)
    assert ran == {"write_stopping": 1, "stopping": 1}, ran  # no trial is rerun
    results = workdir / TINY_RESULTS
    report = (results / "stopping.md").read_text()
    assert "seeds [0] (even ranks)" in report and "seeds [1] (odd ranks)" in report
    assert (results / "figures" / "stopping_lag_excess.png").stat().st_size > 0
    trials = pd.read_csv(results / "stopping_trials.csv")
    metrics = pd.read_csv(results / "tables" / "metrics.csv")
    assert len(trials) == len(RULES) * len(metrics)
    models = trials.merge(metrics, on=["surface", "strategy", "horizon", "seed"]).models
    # every trace records every signal; a path shorter than n0 has one model, so no change
    assert (trials.evaluable | (models < 2)).all() and trials[
        trials.strategy == "gpal"
    ].evaluable.all()
    table = pd.read_csv(results / "stopping.csv")
    assert set(table.rule) == set(RULES) and set(table.strategy) == set(metrics.strategy)


def test_the_evaluation_grid_is_24_fast_gpal_seeds_per_surface_and_horizon(tmp_path: Path) -> None:
    workdir = copy_workflow(tmp_path)
    done = snakemake(workdir, "-n", "-p", "stopping", configfile="workflow/config_stopping.yaml")
    counts = job_counts(done.stdout)
    trials = {rule: n for rule, n in counts.items() if rule.startswith("trial_")}
    surfaces = yaml.safe_load((REPO / "workflow" / "config.yaml").read_text())["surfaces"]
    assert trials == {"trial_gpal": len(surfaces) * 3 * 24} and counts["write_stopping"] == 1
    assert done.stdout.count("--fit fast") == len(surfaces) * 3 * 24


def test_a_configured_rule_reaches_every_trial_and_the_default_passes_none(
    tmp_path: Path,
) -> None:
    """`stopping.stop` adds the rule to every trial's settings; with the default (null) the
    settings are exactly those of a budget-bound run, so no existing trial reruns."""
    workdir = copy_workflow(tmp_path)
    (workdir / "stop.yaml").write_text(
        "stopping:\n  stop: mean_change\n  rules: {mean_change: {threshold: 0.001}}\n"
    )
    stop = snakemake(workdir, "-n", "-p", "--configfile", TINY, "stop.yaml", configfile=None)
    trials = [line for line in stop.stdout.splitlines() if "gpal trial" in line]
    rule = '"stop": "mean_change", "stopping": {"mean_change": {"threshold": 0.001}}'
    assert trials and all(rule in line for line in trials)
    default = snakemake(workdir, "-n", "-p").stdout
    settings = (
        '{"base_seed": 0, "budget_fraction": 0.12, "fit": {}, "n0": 10, "variance_stop": null}'
    )
    trials = [line for line in default.splitlines() if "gpal trial" in line]
    assert trials and all(f"--settings-json '{settings}'" in line for line in trials)
