"""Determinism (issue "Robustness"): the number of parallel jobs changes nothing.

A `-j1` run of the tiny config's parabola trials (``PARABOLA``: the same trial settings,
a results folder of its own) must give bit-identical trace data (every column but the
timing ones, `trace_digest`), `metrics` rows and final maps to the same trials of the
shared `-j2` run.
Random streams hash (base seed, surface, seed) and every job uses one thread, so the job
schedule cannot leak into the results.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from workflow_runs import (
    PARABOLA,
    PARABOLA_RESULTS,
    PARABOLA_SURFACE,
    copy_workflow,
    metrics_of,
    query,
    snakemake,
    trace_digest,
)

from gpal.traces.schema import TIMING_COLUMNS

pytestmark = pytest.mark.pipeline


def test_timing_columns_are_the_only_ones_left_out() -> None:
    assert set(TIMING_COLUMNS) == {"fit_seconds", "step_seconds"}


def test_j1_and_j2_give_identical_traces_and_metrics(tiny_run: Path, tmp_path: Path) -> None:
    workdir = copy_workflow(tmp_path / "tiny_j1")
    snakemake(workdir, "-j1", configfile=PARABOLA)
    surface = PARABOLA_SURFACE
    serial = trace_digest(workdir, PARABOLA_RESULTS)
    parallel = trace_digest(tiny_run, surface=surface)
    assert len(serial) == len(query(workdir, "SELECT * FROM trials", PARABOLA_RESULTS)) > 1
    assert serial == parallel
    pd.testing.assert_frame_equal(
        metrics_of(workdir, PARABOLA_RESULTS), metrics_of(tiny_run, surface=surface)
    )
    finals = (
        f"SELECT * FROM final_predictions WHERE surface = '{surface}'"
        " ORDER BY strategy, horizon, seed, cell"
    )
    pd.testing.assert_frame_equal(query(workdir, finals, PARABOLA_RESULTS), query(tiny_run, finals))
