"""`gpal bench dag`: Snakemake's planning time per study size, on tiny sizes."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from workflow_runs import REPO, gpal_in_process

pytestmark = pytest.mark.pipeline  # each size is one `snakemake -n` of the workflow


def test_bench_dag_writes_its_table_and_csv(tmp_path: Path) -> None:
    out = tmp_path / "bench" / "dag.md"
    done = gpal_in_process(
        "bench", "dag", "--repo", str(REPO), "--sizes", "3", "1", "--out", str(out), cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    table = pd.read_csv(out.with_suffix(".csv"))
    assert list(table.columns) == ["trials", "wall_s", "cpu_s", "peak_mib", "other_cpu_share"]
    assert table.trials.tolist() == [1, 3]  # smallest first
    assert (table.wall_s > 0).all() and (table.cpu_s > 0).all() and (table.peak_mib > 50).all()
    assert "| trials | wall_s |" in out.read_text()
    assert sorted(p.name for p in out.parent.iterdir()) == ["dag.csv", "dag.md"]


def test_bench_dag_needs_a_repository(tmp_path: Path) -> None:
    done = gpal_in_process("bench", "dag", "--repo", str(tmp_path), cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == (
        f"gpal: error: --repo {tmp_path} holds no Snakefile: pass the repository's folder"
    )
