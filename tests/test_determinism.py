"""Determinism (issue "Robustness"): the number of parallel jobs changes nothing.

A `-j1` run of the tiny config must give bit-identical trace data (every column but the
timing ones, `trace_digest`) and an identical `metrics` table to the shared `-j2` run.
Random streams hash (base seed, surface, seed) and every job uses one thread, so the job
schedule cannot leak into the results.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from workflow_runs import copy_workflow, metrics_of, query, snakemake, trace_digest

from gpal.trace_schema import TIMING_COLUMNS

pytestmark = pytest.mark.pipeline


def test_timing_columns_are_the_only_ones_left_out() -> None:
    assert set(TIMING_COLUMNS) == {"fit_seconds", "step_seconds"}


def test_j1_and_j2_give_identical_traces_and_metrics(tiny_run: Path, tmp_path: Path) -> None:
    workdir = copy_workflow(tmp_path / "tiny_j1")
    snakemake(workdir, "-j1")
    serial, parallel = trace_digest(workdir), trace_digest(tiny_run)
    assert len(parallel) == len(query(tiny_run, "SELECT * FROM trials")) > 0
    assert serial == parallel
    pd.testing.assert_frame_equal(metrics_of(workdir), metrics_of(tiny_run))
    finals = "SELECT * FROM final_predictions ORDER BY surface, strategy, horizon, seed, cell"
    pd.testing.assert_frame_equal(query(workdir, finals), query(tiny_run, finals))
