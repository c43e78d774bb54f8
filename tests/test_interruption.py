"""Interrupted runs (issue "Robustness"): `kill -9` leaves no partial trace, and a rerun
completes to exactly the results of an uninterrupted run.

Traces are written to a temporary name in their folder and renamed (storage.write_atomic),
so a killed trial leaves nothing its rerun would mistake for a result.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from workflow_runs import (
    PARABOLA,
    PARABOLA_RESULTS,
    PARABOLA_SURFACE,
    copy_workflow,
    gpal_command,
    metrics_of,
    snakemake,
    snakemake_env,
    trace_digest,
)

from gpal.traces.storage import read_trace

pytestmark = pytest.mark.pipeline

#: One paper-mode trial of 27 samples: long enough (seconds) to be killed mid-run.
TRIAL = [
    *("trial", "--surface", "parabola", "--strategy", "gpal", "--horizon", "1", "--seed", "0"),
    *("--fit", "paper", "--settings-json", '{"budget_fraction": 0.06}'),
]


def _files(folder: Path) -> list[str]:
    """Every file under ``folder`` (hidden temporary files included), or [] if absent."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_killed_trial_leaves_no_trace_and_reruns(tmp_path: Path) -> None:
    out = tmp_path / "traces" / "parabola_gpal_1_0.parquet"
    command = [*gpal_command(), *TRIAL, "--out", str(out)]
    proc = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    assert proc.stderr is not None
    seen = []
    for line in proc.stderr:  # progress lines; models are fitted from sample 10 (37 %) on
        seen.append(line)
        if "(50%)" in line:
            proc.send_signal(signal.SIGKILL)
            break
    assert proc.wait(timeout=60) == -signal.SIGKILL, "".join(seen)
    assert not out.exists()
    assert _files(tmp_path) == []  # no trace and no temporary file anywhere

    rerun = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    trace = read_trace(out)  # schema-checked
    assert len(trace) == 27 and trace["cell"].is_unique
    assert _files(tmp_path) == ["traces/parabola_gpal_1_0.parquet"]


def _wait_for_first_trace(proc: subprocess.Popen[bytes], traces: Path, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not any(traces.rglob("*.parquet")):
        assert proc.poll() is None, "snakemake ended before writing any trace"
        assert time.monotonic() < deadline, "no trace appeared in time"
        time.sleep(0.2)


def _group_is_gone(pgid: int, timeout: float = 30) -> bool:
    """True once no process of the group is left (killed jobs do not write on)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def test_killed_workflow_resumes_to_identical_metrics(tiny_run: Path, tmp_path: Path) -> None:
    """A run of the tiny config's parabola trials, killed once its first trace exists, then
    resumed: its traces and metrics equal those trials of the uninterrupted tiny run."""
    workdir = copy_workflow(tmp_path / "killed")
    traces = workdir / PARABOLA_RESULTS / "traces"
    log = (tmp_path / "killed_run.log").open("wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "snakemake", "-j2", "--configfile", *PARABOLA],
        cwd=workdir,
        env=snakemake_env(),
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,  # its own process group: snakemake and every job it started
    )
    _wait_for_first_trace(proc, traces, timeout=600)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    log.close()
    assert _group_is_gone(proc.pid)
    finished = _files(traces)
    expected = set(trace_digest(tiny_run, surface=PARABOLA_SURFACE))
    assert 1 <= len(finished) < len(expected), "the kill must land mid-way"
    assert not (workdir / PARABOLA_RESULTS / "gpal.duckdb").exists()
    # whatever was left is either a complete trace or a hidden temporary file, never a
    # partial file under a trace's name
    for name in finished:
        path = traces / name
        if not path.name.startswith("."):
            read_trace(path)

    # a killed snakemake leaves its lock behind: --unlock, then resume
    snakemake(workdir, "--unlock", configfile=PARABOLA)
    snakemake(workdir, "-j2", "--rerun-incomplete", configfile=PARABOLA)
    resumed = trace_digest(workdir, PARABOLA_RESULTS)
    assert set(resumed) == expected
    assert resumed == trace_digest(tiny_run, surface=PARABOLA_SURFACE)
    pd.testing.assert_frame_equal(
        metrics_of(workdir, PARABOLA_RESULTS), metrics_of(tiny_run, surface=PARABOLA_SURFACE)
    )
