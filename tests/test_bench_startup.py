"""`gpal bench startup`: a trial process's CPU outside its loop, against its imports."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gpal.benchmarks.startup import import_breakdown, run


def test_the_benchmark_measures_imports_trial_and_loop_and_judges_the_target(
    tmp_path: Path,
) -> None:
    out = tmp_path / "startup.md"
    record = run(out, repeats=1)
    assert json.loads(out.with_suffix(".json").read_text()) == record
    median = record["median"]
    assert 0 < median["imports"] < median["trial"]  # a trial imports torch and gpytorch too
    assert 0 < median["loop"] < median["trial"]
    assert median["outside"] == pytest.approx(median["trial"] - median["loop"])
    assert record["met"] == (median["outside"] <= median["imports"] + record["target_seconds"])
    assert "torch" in record["imports_ms"] and record["machine"]["cores"] >= 1
    assert ("**met**" in out.read_text()) == record["met"]


def test_the_import_breakdown_sums_modules_by_package() -> None:
    breakdown = import_breakdown({})
    assert list(breakdown) == sorted(breakdown, key=lambda name: -breakdown[name])
    assert breakdown["torch"] > breakdown.get("yaml", 0.0)
    assert all("." not in name for name in breakdown)
