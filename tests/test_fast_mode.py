"""``fit: fast``: the paper's model and fit, on a schedule, with an exact posterior in between.

Small and quick on purpose (tiny grids, a few Adam steps); no timing assertions.
"""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import gpytorch
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import torch

from gpal.benchmarks import speed_analysis, speed_report
from gpal.benchmarks.gradient import refit_with_optimizer_class
from gpal.data.surfaces import Surface
from gpal.gp.fit import NegativeLogLikelihood, adam_fit, train
from gpal.gp.learner import Learner
from gpal.gp.model import (
    DTYPE,
    default_raw_vector,
    hyperparameters,
    load_raw_vector,
    new_model,
    raw_vector,
)
from gpal.gp.posterior import GridPosterior
from gpal.gp.schedule import FitSettings, due_for_refit
from gpal.traces.schema import TIMING_COLUMNS
from gpal.traces.storage import to_table
from gpal.trial.simulate import TrialConfig, run_trial
from gpal.validation import compare as compare_fit_modes
from gpal.validation import rule as fit_rule
from gpal.validation import traces as fit_traces

Factory = Callable[..., Surface]
#: A schedule that refits densely, then sparsely, within a 13-sample tiny trial.
TINY_FAST = FitSettings(mode="fast", iterations=5, dense_until=5, refit_growth=0.25, cost_knee=6)


def _data(n: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    rng = np.random.default_rng(seed)
    x = torch.as_tensor(rng.uniform(-1, 1, (n, 2)), dtype=DTYPE)
    y = torch.sin(3 * x[:, 0]) + x[:, 1] ** 2 + 0.05 * torch.as_tensor(rng.normal(size=n))
    return x, y


def _expected_refits(n0: int, n_max: int, s: FitSettings) -> list[bool]:
    """The documented schedule, written out independently of gp.due_for_refit."""
    flags, last = [], None
    for n in range(n0, n_max + 1):
        final = n == n_max and n_max <= s.final_refit_max
        if last is not None and n > s.dense_until and not final:
            growth = s.refit_growth * max(1.0, last / s.cost_knee) ** 2
            refit = n >= max(last + 1, math.ceil((1 + growth) * last - 1e-9))
        else:
            refit = True
        flags.append(refit)
        last = n if refit else last
    return flags


@pytest.fixture(scope="module")
def tiny(make_surface: Factory) -> Surface:
    return make_surface(5)


@pytest.fixture(scope="module")
def traces(tiny: Surface) -> dict[str, pd.DataFrame]:
    """The same tiny trial (13 samples, models from sample 3) in both modes."""
    paper = FitSettings(mode="paper", iterations=5)
    return {
        mode: run_trial(tiny, TrialConfig("tiny", "gpal", "1", seed=3, n0=3, fit=fit))
        for mode, fit in (("paper", paper), ("fast", TINY_FAST))
    }


def test_objective_is_gpytorchs_exact_mll_with_its_gradient() -> None:
    x, y = _data(15)
    model = new_model(x, y)
    with torch.no_grad():  # move away from the defaults so every gradient entry matters
        model.covar_module.raw_outputscale.fill_(0.3)
        model.likelihood.noise_covar.raw_noise.fill_(-2.0)
    model.train()
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(model.likelihood, model)
    loss = -mll(model(x), y)
    loss.backward()
    autograd = torch.cat(
        [
            model.mean_module.raw_constant.grad.reshape(-1),
            model.covar_module.raw_outputscale.grad.reshape(-1),
            model.covar_module.base_kernel.raw_lengthscale.grad.reshape(-1),
            model.likelihood.noise_covar.raw_noise.grad.reshape(-1),
        ]
    )
    objective = NegativeLogLikelihood(x, y)
    raw = raw_vector(model)
    assert objective.value(raw) == pytest.approx(float(loss.detach()), abs=1e-10)
    np.testing.assert_allclose(objective.gradient(raw).numpy(), autograd.numpy(), atol=1e-10)


def test_adam_fit_is_the_papers_training_loop() -> None:
    x, y = _data(12, seed=1)
    reference = new_model(x, y)
    train(reference, iterations=30, lr=0.1)
    raw = adam_fit(NegativeLogLikelihood(x, y), default_raw_vector(), iterations=30, lr=0.1)
    np.testing.assert_allclose(raw.numpy(), raw_vector(reference).numpy(), atol=1e-7)


def test_adam_fit_is_torch_optim_adam_bit_for_bit() -> None:
    """The functional update gives exactly the bits of the optimiser class's step."""
    x, y = _data(20, seed=3)
    objective = NegativeLogLikelihood(x, y)
    reference = refit_with_optimizer_class(objective, default_raw_vector(), 25, 0.1)
    assert torch.equal(adam_fit(objective, default_raw_vector(), iterations=25, lr=0.1), reference)


def test_fast_trace_has_the_paper_schema_and_row_count(traces: dict[str, pd.DataFrame]) -> None:
    paper, fast = traces["paper"], traces["fast"]
    assert len(fast) == len(paper) == 13
    assert list(fast.columns) == list(paper.columns)
    assert to_table(fast).schema.equals(to_table(paper).schema)
    for column in ("step", "phase"):
        assert fast[column].tolist() == paper[column].tolist()
    assert fast["rmse_true"].notna().tolist() == paper["rmse_true"].notna().tolist()
    assert paper.loc[paper["rmse_true"].notna(), "refit"].all()


def test_refit_flags_follow_the_documented_schedule(traces: dict[str, pd.DataFrame]) -> None:
    fast = traces["fast"]
    models = fast[fast["rmse_true"].notna()]
    refit = models["refit"].astype(bool)
    n = (models["step"] + 1).tolist()
    assert refit.tolist() == _expected_refits(n[0], n[-1], TINY_FAST)
    assert not refit.all()  # the schedule did skip refits in this trial
    stale = models[~refit]
    for column in ("outputscale", "lengthscale1", "noise"):  # skipped steps keep the values
        previous = models[column].shift()
        assert (stale[column] == previous[stale.index]).all()


def test_default_schedule_is_dense_then_geometric_then_widening() -> None:
    settings = FitSettings(mode="fast")
    for budget in (221, 313, 1301):
        flags = _flags(budget, settings)
        refits = [n for n, flag in zip(range(10, budget + 1), flags, strict=True) if flag]
        dense = list(range(10, settings.dense_until + 1))
        assert refits == [*dense, *_sparse_refits(settings, budget)]
        assert (refits[-1] == budget) == (budget <= settings.final_refit_max)
    assert _sparse_refits(settings, 221)[:4] == [105, 111, 117, 123]  # every 5 % more data
    assert _sparse_refits(settings, 1301)[-3:] == [622, 756, 997]  # widening above 300
    assert all(due_for_refit(n, n - 1, FitSettings(mode="paper")) for n in range(2, 30))


def _flags(budget: int, settings: FitSettings) -> list[bool]:
    last: int | None = None
    flags = []
    for n in range(10, budget + 1):
        flags.append(due_for_refit(n, last, settings, capacity=budget))
        last = n if flags[-1] else last
    return flags


def _sparse_refits(s: FitSettings, n_max: int) -> list[int]:
    """Refits after the dense phase, from the docstring's formula."""
    out, last = [], s.dense_until
    while True:
        growth = s.refit_growth * max(1.0, last / s.cost_knee) ** 2
        last = max(last + 1, math.ceil((1 + growth) * last - 1e-9))
        if last >= n_max:  # the budget's model: refitted if scheduled or small enough
            return [*out, n_max] if last == n_max or n_max <= s.final_refit_max else out
        out.append(last)


def test_fast_with_every_step_refitted_reproduces_paper(tiny: Surface) -> None:
    """The fast implementation of the fit is the paper's: only the schedule differs."""
    dense = FitSettings(mode="fast", iterations=5, dense_until=10**6)
    paper = FitSettings(mode="paper", iterations=5)
    runs = [
        run_trial(tiny, TrialConfig("tiny", "gpal", "1", 3, n0=3, fit=f)) for f in (dense, paper)
    ]
    assert runs[0]["cell"].tolist() == runs[1]["cell"].tolist()
    for column in ("rmse_true", "loo_rmse", "outputscale", "lengthscale1", "noise", "nll"):
        np.testing.assert_allclose(runs[0][column], runs[1][column], rtol=1e-6, atol=1e-9)


def test_incremental_posterior_equals_from_scratch_at_the_end_of_a_fast_run(
    traces: dict[str, pd.DataFrame], tiny: Surface
) -> None:
    fast = traces["fast"]
    cells = fast["cell"].tolist()
    y = fast["y_obs"].to_numpy()
    settings = FitSettings(mode="fast", iterations=5, dense_until=4, refit_growth=1.0)
    learner = Learner(tiny.grid.coords, capacity=100, settings=settings)  # no final refit
    refits = [learner.update(cells[:n], y[:n]).refit for n in range(3, len(cells) + 1)]
    assert refits[-4:] == [False] * 4  # the last models were exact appends
    assert learner.raw is not None and learner.posterior is not None
    scratch = GridPosterior(learner.raw, torch.as_tensor(tiny.grid.coords), 100)
    scratch.reset(cells, y)
    grown = learner.posterior
    assert grown.cells == scratch.cells
    np.testing.assert_allclose(grown.mean, scratch.mean, rtol=0, atol=1e-8)
    np.testing.assert_allclose(grown.variance, scratch.variance, rtol=0, atol=1e-8)
    np.testing.assert_allclose(grown.loo_residuals(), scratch.loo_residuals(), rtol=0, atol=1e-8)
    assert grown.neg_log_marginal_likelihood() == pytest.approx(
        scratch.neg_log_marginal_likelihood(), abs=1e-8
    )


def test_a_refit_keeps_the_fitted_raw_vector_and_records_its_hyperparameters() -> None:
    x, y = _data(8, seed=2)
    learner = Learner(x.numpy(), capacity=8, settings=FitSettings(mode="fast", iterations=7))
    record = learner.update(list(range(8)), y.numpy())
    raw = adam_fit(NegativeLogLikelihood(x, y), default_raw_vector(), 7, 0.1)
    model = new_model(x, y)
    load_raw_vector(model, raw)
    assert record.refit
    assert learner.raw is not None and torch.equal(learner.raw, raw)
    assert record.hyperparameters == hyperparameters(model)


def test_validate_end_to_end_on_traces(
    traces: dict[str, pd.DataFrame], tiny: Surface, tmp_path: Path
) -> None:
    from gpal.database.build import surface_facts

    for mode, trace in traces.items():
        for seed in (0, 1):
            path = tmp_path / f"fit={mode}/surface=tiny/strategy=gpal/horizon=1/seed={seed}.parquet"
            path.parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(to_table(trace.assign(seed=seed)), path)
    index = fit_traces.find_traces(tmp_path)
    assert len(index) == 4
    verdict = compare_fit_modes.run(index, tmp_path / "out", lambda name: surface_facts(tiny))
    assert verdict.claims is None and verdict.shadow is None and not verdict.passed
    table = pd.read_csv(tmp_path / "out" / "fast_vs_paper.csv")
    assert list(table["metric"]) == list(fit_rule.METRICS)
    assert set(table["status"]) == {"too few pairs"}  # two seeds: fewer pairs than a cell needs
    text = (tmp_path / "out" / "fast_vs_paper.md").read_text()
    assert text.rstrip().splitlines()[-1] == verdict.line()
    for part in ("Part 1", "Part 2", "Part 3", "Part 4"):
        assert f"## {part}" in text or f"### {part}" in text
    assert (tmp_path / "out" / "fast_vs_paper_cells.png").exists()
    paths = fit_traces.path_agreement(index)
    assert list(paths["seed"]) == [0, 1] and set(paths["samples"]) == {len(traces["paper"])}
    assert "Path agreement" in text
    compare_fit_modes.run(
        index, tmp_path / "svg", lambda name: surface_facts(tiny), figure_format="svg"
    )
    svg_text = (tmp_path / "svg" / "fast_vs_paper.md").read_text()
    for kind in ("cells", "shadow"):  # part 4 is not run here: only part 2 shows its figure
        assert (tmp_path / "svg" / f"fast_vs_paper_{kind}.svg").read_bytes().startswith(b"<?xml")
    assert "(fast_vs_paper_cells.svg)" in svg_text and ".png" not in svg_text


def test_first_divergence_is_the_first_sample_where_paths_differ() -> None:
    paper = np.array([4, 7, 1, 3])
    assert fit_traces.first_divergence(paper, np.array([4, 7, 2, 3])) == 3.0
    assert fit_traces.first_divergence(paper, np.array([9, 7, 1, 3])) == 1.0
    assert np.isnan(fit_traces.first_divergence(paper, paper.copy()))
    assert fit_traces.first_divergence(paper, paper[:3]) == 4.0


def test_speed_step_table_sums_to_the_trial_time(traces: dict[str, pd.DataFrame]) -> None:
    trace = traces["fast"]
    table = speed_analysis.step_table(trace, block=5)
    assert table["block_seconds"].sum() == pytest.approx(trace["step_seconds"].sum())
    assert table["refits"].sum() == int(trace["refit"].fillna(False).sum())
    assert set(TIMING_COLUMNS) <= set(trace.columns)


def test_speed_equivalence_check_detects_a_different_path(traces: dict[str, pd.DataFrame]) -> None:
    paper = traces["paper"]
    same = speed_analysis.equivalence(paper, paper.copy())
    assert same == {"same_path": True, "parts_at_sample": None, "max_abs_rmse_difference": 0.0}
    moved = paper.copy()
    moved.loc[moved.index[3], "cell"] = -1
    assert speed_analysis.equivalence(paper, moved)["parts_at_sample"] == 4.0


def test_import_seconds_sums_self_time_per_top_level_package() -> None:
    log = "\n".join(
        [
            "import time: self [us] | cumulative | imported package",
            "import time:       200 |        200 |     torch._C",
            "import time:      1000 |       1300 |   torch",
            "import time:        50 |         50 | json",
            "gpal: a line that is not an import",
        ]
    )
    assert speed_analysis.import_seconds(log) == pytest.approx({"torch": 0.0012, "json": 0.00005})
    real = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", "import json"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert speed_analysis.import_seconds(real.stderr)["json"] > 0


def test_startup_section_splits_the_fast_process_time() -> None:
    fast = speed_analysis.TrialRun(
        "parabola", "gpal", "3", 0, "fast", 10, 2, 3.0, 1.0, 0.9, 0.8, 300.0
    )
    imports = {f"pkg{i}": 0.1 for i in range(8)}
    lines = speed_report.startup_lines({"runs": [asdict(fast)], "imports": imports})
    text = "\n".join(lines)
    assert "trial loop 1.00 s + 2.00 s outside the loop" in text
    assert "0.80 s in all; the remaining 1.20 s" in text
    assert "| pkg0 | 0.100 |" in text and "| 2 other packages | 0.200 |" in text


def test_grid_section_reports_the_measured_time_and_its_notes(tmp_path: Path) -> None:
    record = tmp_path / "grid_seconds.txt"
    record.write_text('{"seconds": 612.34, "fit_mode": "fast", "commit": "abc123"}')
    text = "\n".join(speed_report.grid_lines(speed_analysis.read_grid_seconds(record)))
    assert f"612.3 s (fit_mode fast, commit abc123) (from `{record}`)" in text
    record.write_text("653.8\n")  # a bare number, as `/usr/bin/time -f %e` writes it
    assert f"653.8 s (from `{record}`)" in "\n".join(
        speed_report.grid_lines(speed_analysis.read_grid_seconds(record))
    )
    assert "Not measured" in "\n".join(speed_report.grid_lines(None))


def test_a_fast_mode_trial_imports_no_sympy() -> None:
    """A fast-mode trial builds no GPyTorch ScaleKernel, whose construction calls
    torch.broadcast_shapes and so imports SymPy (a large share of a trial's start-up)."""
    code = (
        "import sys\n"
        "from gpal.data.surfaces import build_surface, load_catalog\n"
        "from gpal.gp.schedule import FitSettings\n"
        "from gpal.trial.simulate import TrialConfig, run_trial\n"
        "surface = build_surface(load_catalog()['parabola'])\n"
        "config = TrialConfig(surface='parabola', strategy='gpal', horizon='1', seed=0,\n"
        "                     budget_samples=14, fit=FitSettings(mode='fast', iterations=3))\n"
        "assert len(run_trial(surface, config)) == 14\n"
        "print(sorted(m for m in ('sympy', 'torch.fx.experimental.symbolic_shapes')"
        " if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]", done.stdout
