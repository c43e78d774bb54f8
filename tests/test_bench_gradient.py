"""`gpal bench gradient`: the closed-form gradient timed against autograd, on tiny sizes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import torch

from gpal.benchmarks.gradient import RTOL, AutogradObjective, GradientBenchError, parabola_data
from gpal.benchmarks.gradient import run as run_gradient_bench
from gpal.gp.fit import NegativeLogLikelihood
from gpal.gp.model import default_raw_vector

GPAL = [sys.executable, "-m", "gpal.cli"]


def test_bench_gradient_writes_its_table_and_csv(tmp_path: Path) -> None:
    out = tmp_path / "bench" / "gradient.md"
    done = subprocess.run(
        [*GPAL, "bench", "gradient", "--sizes", "4", "7", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    table = pd.read_csv(out.with_suffix(".csv"))
    assert table["n"].tolist() == [4, 7]
    timed = ["closed_form_us", "autograd_us", "baseline_us", "refit_ms", "refit_optimizer_class_ms"]
    assert (table[timed] > 0).all().all()
    assert (table["max_rel_diff"] <= RTOL).all()
    assert (table["refit_max_abs_diff"] == 0).all()
    text = out.read_text()
    assert "| n | closed_form_us |" in text and text.count("\n| 4 |") == 1
    assert f"-> {out}" in done.stderr


def test_autograd_objective_is_the_fast_fits_objective() -> None:
    x, y = parabola_data(9)
    raw = default_raw_vector() + torch.tensor([0.1, 0.3, -0.2, 0.4, -1.0], dtype=torch.float64)
    autograd = AutogradObjective(x, y)
    closed = NegativeLogLikelihood(x, y)
    assert float(autograd.loss(raw)) == pytest.approx(closed.value(raw), rel=1e-12)
    torch.testing.assert_close(closed.gradient(raw), autograd.gradient(raw), rtol=1e-9, atol=0)


def test_disagreeing_gradients_fail_after_writing_the_table(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def wrong(self: NegativeLogLikelihood, raw: torch.Tensor) -> torch.Tensor:
        return torch.zeros_like(raw)

    monkeypatch.setattr(NegativeLogLikelihood, "gradient", wrong)
    out = tmp_path / "gradient.md"
    with pytest.raises(GradientBenchError, match=r"differ .* at n = 4"):
        run_gradient_bench(out, (4,), min_run_seconds=0.01)
    assert out.with_suffix(".csv").exists()


def test_a_refit_that_is_not_torchs_adam_fails_after_writing_the_table(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def plain_gradient_descent(
        objective: NegativeLogLikelihood, raw0: torch.Tensor, iterations: int, lr: float
    ) -> torch.Tensor:
        raw = raw0.clone()
        for _ in range(iterations):
            raw -= lr * objective.gradient(raw)
        return raw

    monkeypatch.setattr("gpal.benchmarks.gradient.adam_fit", plain_gradient_descent)
    out = tmp_path / "gradient.md"
    with pytest.raises(GradientBenchError, match=r"torch.optim.Adam differs .* n = \[4\]"):
        run_gradient_bench(out, (4,), min_run_seconds=0.01)
    assert out.exists() and out.with_suffix(".csv").exists()


def test_size_beyond_the_grid_is_a_one_line_error(tmp_path: Path) -> None:
    done = subprocess.run(
        [*GPAL, "bench", "gradient", "--sizes", "5000", "--out", str(tmp_path / "g.md")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode != 0
    assert "size 5000 is outside 2..441" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
