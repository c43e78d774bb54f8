"""`gpal bench lapack`: the refit's LAPACK calls through torch and SciPy, and a dense
refit's iteration against them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gpal.benchmarks.lapack import run, scipy_lapack
from gpal.benchmarks.machine import covariance_matrix, refit_algebra


def test_torch_and_scipy_compute_the_same_inverse() -> None:
    k = covariance_matrix(60)
    by_torch = refit_algebra(k).numpy()
    by_scipy = np.tril(scipy_lapack(k.numpy().copy(order="F")))  # potri fills one triangle
    np.testing.assert_allclose(np.tril(by_torch), by_scipy, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(by_torch @ k.numpy(), np.eye(60), atol=1e-8)


def test_the_benchmark_writes_both_tables_with_the_machine(tmp_path: Path) -> None:
    out = tmp_path / "lapack.md"
    record = run(out, lapack_sizes=(40, 80), dense_sizes=(25,), min_run_seconds=0.02)
    assert json.loads(out.with_suffix(".json").read_text()) == record
    assert [row["n"] for row in record["lapack"]] == [40, 80]
    for row in record["lapack"]:
        assert row["torch_mkl_ms"] > 0 and row["scipy_openblas_ms"] > 0
        assert row["fastest"] in ("torch", "scipy") and row["torch_over_fastest"] >= 1
    (dense,) = record["iteration"]
    ratio = dense["iteration_us"] / dense["lapack_us"]
    assert dense["iteration_over_lapack"] == pytest.approx(ratio, rel=1e-12)
    assert record["gpal_uses"] == "torch" and record["machine"]["cores"] >= 1
    text = out.read_text()
    assert "| 80 |" in text and record["machine"]["cpu_model"] in text
