"""`snakemake stopping` on the tiny config: the rules on every trace of a finished run."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest
import yaml
from test_pipeline import job_counts
from workflow_runs import REPO, copy_workflow, snakemake

from gpal.stopping import RULES

pytestmark = pytest.mark.pipeline


def test_the_stopping_target_reports_on_the_tiny_run(tiny_run: Path, tmp_path: Path) -> None:
    workdir = tmp_path / "run"
    shutil.copytree(tiny_run, workdir, symlinks=True)  # the shared run stays untouched
    done = snakemake(workdir, "-j1", "stopping")
    ran = job_counts(done.stdout + done.stderr)
    assert ran == {"write_stopping": 1, "stopping": 1}, ran  # no trial is rerun
    results = workdir / "results"
    report = (results / "stopping.md").read_text()
    assert "seeds [0] (even ranks)" in report and "seeds [1] (odd ranks)" in report
    assert (results / "figures" / "stopping_lag_excess.png").stat().st_size > 0
    trials = pd.read_csv(results / "stopping_trials.csv")
    metrics = pd.read_csv(results / "tables" / "metrics.csv")
    assert len(trials) == len(RULES) * len(metrics)
    assert trials.evaluable.all()  # the tiny run's traces record every signal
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
