"""Numerical robustness and the guards in front of the database (issue "Robustness").

- A Cholesky that fails is retried with growing jitter; the jitter is recorded per model
  and the posterior stays finite.
- `gpal check-traces` fails loudly, naming file and column, on NaN / infinite values or a
  model column lost after the first model; rule `check_traces` gates `build_database`.
- `gpal build-db` refuses a missing or malformed trace, naming it, and never leaves a
  half-written database or temporary file: an existing database stays as it was.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch
from workflow_runs import TINY_RESULTS, gpal_in_process, snakemake, trace_digest

import gpal.database.write
import gpal.gp.linalg
from gpal.data.grid import Grid
from gpal.data.surfaces import Surface
from gpal.database.build import build_database
from gpal.gp.model import DTYPE, MIN_NOISE, new_model
from gpal.gp.posterior import GridPosterior
from gpal.traces.storage import write_surface
from gpal.trial.simulate import TrialConfig, run_trial

# --- jitter -------------------------------------------------------------------------------


def test_singular_kernel_matrix_is_rescued_by_jitter() -> None:
    """Lengthscale 100 on a 6 x 6 grid in [-1, 1]^2 makes K numerically rank one; with an
    outputscale of 1e13 a noise near its floor (1.5e-4) is below float64 resolution, so
    the plain Cholesky fails."""
    grid = Grid(np.linspace(-1, 1, 6), np.linspace(-1, 1, 6))
    x = torch.as_tensor(grid.coords, dtype=DTYPE)
    cells = list(range(0, 36, 2))
    y = np.asarray(grid.coords[cells, 0] + 2.0)
    model = new_model(x[cells], torch.as_tensor(y, dtype=DTYPE))
    model.covar_module.outputscale = 1e13
    model.likelihood.noise = 1.5 * MIN_NOISE
    model.covar_module.base_kernel.lengthscale = torch.tensor([[100.0, 100.0]], dtype=DTYPE)
    k_xx = model.covar_module(x[cells]).to_dense().detach()
    noise = float(model.likelihood.noise.detach())
    plain = torch.linalg.cholesky_ex(k_xx + noise * torch.eye(len(cells), dtype=DTYPE))
    assert int(plain.info) != 0  # the premise: without jitter it fails

    posterior = GridPosterior.of_model(model, x, capacity=len(cells))
    posterior.reset(cells, y)
    assert posterior.jitter > 0
    assert np.isfinite(posterior.mean).all() and np.isfinite(posterior.variance).all()
    assert np.isfinite(posterior.loo_residuals()).all()
    assert np.isfinite(posterior.neg_log_marginal_likelihood())
    assert np.abs(posterior.mean[cells] - y).max() < 1e-3  # still fits the data it saw


class _FlakyLinalg:
    """``torch.linalg`` whose ``cholesky_ex`` reports failure on the first attempt of every
    GridPosterior factorisation (the hyperparameter fit's own factorisations are left be)."""

    def __init__(self) -> None:
        self.failures = 0
        self._failed_last = False

    def cholesky_ex(self, matrix: torch.Tensor, *args: object, **kwargs: object):
        chol, info = torch.linalg.cholesky_ex(matrix, *args, **kwargs)
        # frame 1 is the shared cholesky_with_jitter, frame 2 the code that asked for it
        if not isinstance(sys._getframe(2).f_locals.get("self"), GridPosterior):
            return chol, info
        fail = not self._failed_last  # fail, succeed, fail, ...: each reset's first try fails
        self._failed_last = fail
        if fail:
            self.failures += 1
            return chol, torch.ones_like(info)
        return chol, info

    def __getattr__(self, name: str) -> object:
        return getattr(torch.linalg, name)


class _TorchWithFlakyCholesky:
    """``torch`` as gpal.gp.linalg sees it, but with :class:`_FlakyLinalg` (GPyTorch unaffected)."""

    def __init__(self) -> None:
        self.linalg = _FlakyLinalg()

    def __getattr__(self, name: str) -> object:
        return getattr(torch, name)


def test_trace_records_jitter_of_a_failed_cholesky(
    monkeypatch: pytest.MonkeyPatch, tiny_trace: tuple[Surface, TrialConfig, pd.DataFrame]
) -> None:
    surface, config, plain = tiny_trace
    flaky = _TorchWithFlakyCholesky()
    monkeypatch.setattr(gpal.gp.linalg, "torch", flaky)
    trace = run_trial(surface, config)
    models = trace[trace["rmse_true"].notna()]
    assert flaky.linalg.failures == len(models) > 0  # paper mode: one reset per model
    assert (models["jitter"] > 0).all()
    assert (plain.loc[plain["rmse_true"].notna(), "jitter"] == 0).all()
    numeric = models.select_dtypes("number").drop(columns=["fit_seconds", "step_seconds"])
    # the signals that compare with the previous model have none to compare with at the first
    previous = ["mean_change", "hp_change", "nlpd_ahead"]
    assert np.isfinite(
        numeric.drop(columns=["distance_3d_cum", *previous], errors="ignore").to_numpy(float)
    ).all()
    assert np.isfinite(numeric[previous].iloc[1:].to_numpy(float)).all()
    # the jitter (1e-10 x the mean diagonal) barely moves the posterior
    np.testing.assert_allclose(models["rmse_true"], plain["rmse_true"].dropna(), rtol=1e-4)
    assert list(trace["cell"]) == list(plain["cell"])


# --- gpal check-traces --------------------------------------------------------------------


def _doctor(source: Path, dest: Path, column: str, edit: Callable[[list], None]) -> Path:
    """A copy of ``source`` with ``edit`` applied to one column's values (None = null)."""
    table = pq.read_table(source)
    values = table.column(column).to_pylist()  # nulls stay None
    edit(values)
    index = table.schema.get_field_index(column)
    field = table.schema.field(index)
    array = pa.array(values, type=field.type, from_pandas=False)  # NaN stays NaN
    pq.write_table(table.set_column(index, field, array), dest)
    return dest


def test_check_traces_passes_a_good_trace_and_writes_the_flag(good_trace: Path) -> None:
    table = pq.read_table(good_trace)
    assert table.column("rmse_true").null_count == 2  # nulls before the first model: fine
    flag = good_trace.parent.parent / "checks" / "traces_ok.txt"
    result = gpal_in_process(
        "check-traces", str(good_trace), "--out", str(flag), cwd=good_trace.parent
    )
    assert result.returncode == 0, result.stderr
    assert result.stderr.strip() == "check-traces: 1 traces ok"
    assert flag.read_text().startswith("1 traces: no NaN or infinite value")


def _set(row: int, value: object) -> Callable[[list], None]:
    def edit(values: list) -> None:
        values[row] = value

    return edit


DOCTORED = {
    "inf RMSE": ("rmse_true", _set(5, float("inf")), "column rmse_true has 1 NaN or infinite"),
    "NaN variance": ("var_mean", _set(-1, float("nan")), "column var_mean has 1 NaN or infinite"),
    "-inf distance": ("distance_cum", _set(0, float("-inf")), "column distance_cum has 1 NaN"),
    "lost LOO RMSE": ("loo_rmse", _set(4, None), "column loo_rmse is null after the first model"),
    "lost argmin": ("pred_argmin_cell", _set(6, None), "pred_argmin_cell is null after"),
    "negative variance": ("var_mean", _set(5, -0.25), "column var_mean has 1 negative value"),
    "repeated cell": ("cell", lambda v: v.__setitem__(7, v[2]), "is sampled twice (steps 2 and 7)"),
    "cell off the grid": ("cell", _set(6, 25), "holds cell 25 at step 6, outside the grid of 25"),
}


@pytest.mark.parametrize("case", sorted(DOCTORED))
def test_check_traces_names_file_and_column_of_a_doctored_trace(
    good_trace: Path, case: str
) -> None:
    column, edit, needle = DOCTORED[case]
    bad = _doctor(good_trace, good_trace.with_name("bad.parquet"), column, edit)
    flag = good_trace.parent / "ok.txt"
    result = gpal_in_process(
        "check-traces", str(good_trace), str(bad), "--out", str(flag), cwd=bad.parent
    )
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert str(bad) in lines[0] and needle in lines[0] and "rerun its trial" in lines[0]
    assert not flag.exists()


def test_check_traces_reports_every_bad_file(good_trace: Path) -> None:
    one = _doctor(good_trace, good_trace.with_name("one.parquet"), "nll", _set(3, np.inf))
    two = _doctor(good_trace, good_trace.with_name("two.parquet"), "noise", _set(9, np.nan))
    result = gpal_in_process(
        "check-traces", str(one), str(good_trace), str(two), cwd=good_trace.parent
    )
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 2
    assert str(one) in lines[0] and "column nll" in lines[0]
    assert str(two) in lines[1] and "column noise" in lines[1]


# --- gpal build-db ------------------------------------------------------------------------


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def database(good_trace: Path) -> Path:
    """A database built from the good trace: what a failing rebuild must leave alone."""
    root = good_trace.parent.parent
    out = root / "results" / "gpal.duckdb"
    surfaces = str(root / "surfaces" / "tiny.parquet")
    result = gpal_in_process(
        "build-db", "--traces", str(good_trace), "--surfaces", surfaces, "--out", str(out), cwd=root
    )
    assert result.returncode == 0, result.stderr
    return out


def _missing(path: Path) -> Path:
    return path.with_name("missing.parquet")


def _wrong_schema(path: Path) -> Path:
    table = pq.read_table(path)
    bad = path.with_name("renamed.parquet")
    pq.write_table(
        table.rename_columns(["nll2" if n == "nll" else n for n in table.column_names]), bad
    )
    return bad


def _not_parquet(path: Path) -> Path:
    bad = path.with_name("garbage.parquet")
    bad.write_bytes(b"PAR1 but not really")
    return bad


def _twice(path: Path) -> Path:
    return Path(shutil.copy2(path, path.with_name("copy.parquet")))


def _misplaced(path: Path) -> Path:
    """The gpal trace copied into the place of a spiral trial."""
    bad = path.parent / "strategy=spiral" / "seed=3.parquet"
    bad.parent.mkdir()
    return Path(shutil.copy2(path, bad))


def _off_the_grid(path: Path) -> Path:
    """The gpal trace with one cell outside its grid (what check-traces refuses)."""
    return _doctor(path, path.with_name("off.parquet"), "cell", _set(6, 25))


def _another_map(path: Path) -> Path:
    """The gpal trace as if run on another map of the same grid and settings: its truth
    differs from the surface file's at one visited cell."""
    return _doctor(
        path, path.with_name("other_map.parquet"), "y_true", lambda v: v.__setitem__(4, v[4] + 0.5)
    )


BAD_TRACES = {
    "same trial twice": (_twice, "is the same trial as", "pass each trial once"),
    "run on another map": (_another_map, "was run on another map than surface tiny", "step 4"),
    "a cell off the grid": (_off_the_grid, "holds cell 25 at step 6, outside the grid of 25"),
    "keys unlike its path": (_misplaced, "holds strategy 'gpal' but its path says 'spiral'"),
    "missing": (_missing, "expected trace", "is missing", "rerun the trial"),
    "wrong schema": (_wrong_schema, "does not match the trace schema", "missing ['nll']", "rerun"),
    "not Parquet": (_not_parquet, "is unreadable", "delete it and rerun"),
}


@pytest.mark.parametrize("case", sorted(BAD_TRACES))
def test_build_db_refuses_a_bad_trace_and_keeps_the_database(
    good_trace: Path, database: Path, case: str
) -> None:
    make, *needles = BAD_TRACES[case]
    bad = make(good_trace)
    before = _sha256(database)
    root = good_trace.parent.parent
    result = gpal_in_process(
        "build-db", "--traces", str(good_trace), str(bad),
        "--surfaces", str(root / "surfaces" / "tiny.parquet"), "--out", str(database),
        cwd=root,
    )  # fmt: skip
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert str(bad) in lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert _sha256(database) == before
    assert sorted(p.name for p in database.parent.iterdir()) == ["gpal.duckdb"]


def _settings(good_trace: Path, **changes: object) -> str:
    """--expect-settings for the good trace's strategy on its surface: its own settings,
    then ``changes``."""
    config = pq.read_schema(good_trace).metadata[b"gpal.trial_config"]
    settings = {k: v for k, v in json.loads(config).items() if k in SETTINGS}
    for key, value in changes.items():
        if key.startswith("fit."):
            settings["fit"][key[4:]] = value
        else:
            settings[key] = value
    return json.dumps({"gpal": {"tiny": settings}})


SETTINGS = ("n0", "budget_fraction", "base_seed", "variance_stop", "fit")
OTHER_SETTINGS = {
    "n0": ({"n0": 4}, "was run with n0=3, but the run asks for 4"),
    "fit mode": ({"fit.mode": "fast"}, "fit.mode='paper', but the run asks for 'fast'"),
    "budget": ({"budget_fraction": 0.25}, "budget_fraction=0.5, but the run asks for 0.25"),
    "base seed": ({"base_seed": 7}, "was run with base_seed=0, but the run asks for 7"),
    "surface budget": (
        {"budget_samples": 9},
        "was run with budget_samples=None, but the run asks for 9",
    ),
}


@pytest.mark.parametrize("case", sorted(OTHER_SETTINGS))
def test_build_db_refuses_a_trace_run_with_other_settings(
    good_trace: Path, database: Path, case: str
) -> None:
    changes, needle = OTHER_SETTINGS[case]
    before = _sha256(database)
    root = good_trace.parent.parent
    surfaces = str(root / "surfaces" / "tiny.parquet")
    ok = gpal_in_process(
        "build-db", "--traces", str(good_trace), "--surfaces", surfaces, "--out", str(database),
        "--expect-settings", _settings(good_trace), cwd=root,
    )  # fmt: skip
    assert ok.returncode == 0, ok.stderr  # its own settings pass
    before = _sha256(database)
    result = gpal_in_process(
        "build-db", "--traces", str(good_trace), "--surfaces", surfaces, "--out", str(database),
        "--expect-settings", _settings(good_trace, **changes), cwd=root,
    )  # fmt: skip
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and str(good_trace) in lines[0] and needle in lines[0], lines
    assert _sha256(database) == before


def test_build_db_refuses_a_trace_of_other_noise(
    good_trace: Path, database: Path, make_surface: Callable[..., Surface]
) -> None:
    """The surface file says variance 0.05; the trace was run on variance 0.02."""
    root = good_trace.parent.parent
    other = root / "other" / "tiny.parquet"
    write_surface(make_surface(5, variance=0.05), other)
    before = _sha256(database)
    result = gpal_in_process(
        "build-db", "--traces", str(good_trace), "--surfaces", str(other), "--out", str(database),
        "--expect-settings", _settings(good_trace), cwd=root,
    )  # fmt: skip
    assert result.returncode == 2
    assert "noise_variance=0.02, but the run asks for 0.05" in result.stderr, result.stderr
    assert _sha256(database) == before


def test_failure_while_writing_leaves_no_half_written_database(
    good_trace: Path, database: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The build fails after the temporary database exists (bad SQL): the old one stays."""
    before = _sha256(database)
    monkeypatch.setattr(gpal.database.write, "sql", lambda name: "SELECT * FROM no_such_table")
    root = good_trace.parent.parent
    with pytest.raises(Exception, match="no_such_table"):
        build_database([good_trace], [root / "surfaces" / "tiny.parquet"], database)
    assert _sha256(database) == before
    assert sorted(p.name for p in database.parent.iterdir()) == ["gpal.duckdb"]


# --- the pipeline gate -------------------------------------------------------------------


@pytest.mark.pipeline
def test_pipeline_checks_traces_before_building_the_database(tiny_run: Path) -> None:
    flag = tiny_run / TINY_RESULTS / "checks" / "traces_ok.txt"
    assert flag.read_text().startswith(f"{len(trace_digest(tiny_run))} traces: no NaN")
    out = snakemake(tiny_run, "-n", "--forcerun", "check_traces").stdout
    assert "build_database" in out  # the database depends on the check


@pytest.mark.pipeline
def test_pipeline_refuses_a_doctored_trace(tiny_run: Path, tmp_path: Path) -> None:
    """A trace gone bad after the run: check_traces fails, naming it, and the existing
    database is neither rebuilt nor touched."""
    workdir = tmp_path / "doctored"
    shutil.copytree(tiny_run, workdir, symlinks=True)
    trace = sorted((workdir / TINY_RESULTS / "traces").rglob("*.parquet"))[-1]
    _doctor(trace, trace, "rmse_true", _set(-1, float("inf")))
    database = workdir / TINY_RESULTS / "gpal.duckdb"
    before = _sha256(database)
    result = snakemake(workdir, "-j1", check=False)
    assert result.returncode != 0
    log = (workdir / TINY_RESULTS / "logs" / "check_traces.log").read_text()
    relative = str(trace.relative_to(workdir))
    assert f"trace {relative}: column rmse_true has 1 NaN or infinite" in log
    assert _sha256(database) == before
    assert not (workdir / TINY_RESULTS / "checks" / "traces_ok.txt").exists()
