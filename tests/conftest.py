"""Shared fixtures for the gpal unit tests: tiny surfaces, cheap fits, the raw-data mirror.

Everything here is small on purpose (5 x 5 or 7 x 7 grids, a handful of Adam steps).
The suite runs on two pytest-xdist workers (``addopts`` in pyproject.toml), one module
per worker at a time, in the order of ``pytest_collection_modifyitems``: the longest
end-to-end modules first, then the other ``pipeline`` ones, so that their runs overlap
with the unit tests.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from gpal.data.grid import Grid
from gpal.data.surfaces import Surface
from gpal.gp.schedule import FitSettings
from gpal.trial.simulate import TrialConfig, run_trial

torch.set_num_threads(1)  # the suite is specified for one core, like a Snakemake job

#: A few Adam steps: the model is the paper's, only the optimiser is cut short.
CHEAP_FIT = FitSettings(iterations=5)

SurfaceFactory = Callable[..., Surface]


def lattice(n1: int, n2: int | None = None) -> Grid:
    """A grid on [-1, 1] with n1 x n2 cells (one spacing when n1 == n2)."""
    n2 = n1 if n2 is None else n2
    return Grid(np.round(np.linspace(-1, 1, n1), 12), np.round(np.linspace(-1, 1, n2), 12))


@pytest.fixture(scope="session")
def make_grid() -> Callable[..., Grid]:
    """``make_grid(n1, n2=None)``: an n1 x n2 grid on [-1, 1]."""
    return lattice


@pytest.fixture(scope="session")
def cheap_fit() -> FitSettings:
    return CHEAP_FIT


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The raw-data mirror (LAMP and DEM rasters), read in place, never copied."""
    default = Path(__file__).resolve().parents[2] / "shared" / "data"
    return Path(os.environ.get("GPAL_RAW_MIRROR", default))


@pytest.fixture(scope="session")
def make_surface() -> SurfaceFactory:
    """Build a tiny parabola-like surface: ``make_surface(n=7, noise="gaussian")``."""

    def build(
        n: int = 7,
        n2: int | None = None,
        noise: str = "gaussian",
        variance: float = 0.02,
        name: str = "tiny",
    ) -> Surface:
        grid = lattice(n, n2)
        truth = grid.coords[:, 0] ** 2 + grid.coords[:, 1] ** 2
        return Surface(name, grid, truth, noise, variance if noise != "none" else 0.0)  # type: ignore[arg-type]

    return build


@pytest.fixture(scope="session")
def tiny_trace(make_surface: SurfaceFactory) -> tuple[Surface, TrialConfig, pd.DataFrame]:
    """One short gpal trial on a 5 x 5 grid (13 samples, models from sample 3)."""
    surface = make_surface(5)
    config = TrialConfig("tiny", "gpal", "1", seed=3, n0=3, fit=CHEAP_FIT)
    return surface, config, run_trial(surface, config)


def small_database(
    root: Path, surface: Surface, configs: list[TrialConfig]
) -> tuple[Path, list[pd.DataFrame]]:
    """``root/gpal.duckdb`` of one trial per config on ``surface`` (each trace with its
    final map, as `gpal trial` writes it), and the traces."""
    from gpal.database.build import build_database
    from gpal.traces.storage import write_surface, write_trace

    write_surface(surface, root / "tiny.parquet")
    paths, traces = [], []
    for k, config in enumerate(configs):
        trace = run_trial(surface, config)
        path = root / f"trace_{k}.parquet"
        meta = {**config.as_dict(), "surface_info": surface.describe()}
        write_trace(trace, path, meta, final_posterior=trace.attrs.get("final_posterior"))
        paths.append(path)
        traces.append(trace)
    build_database(paths, [root / "tiny.parquet"], root / "gpal.duckdb", min_settled=3)
    return root / "gpal.duckdb", traces


@pytest.fixture(scope="session")
def parabola_database(tmp_path_factory: pytest.TempPathFactory, make_surface) -> Path:
    """A database of two short gpal trials on a small noiseless ``parabola`` (a surface
    of the paper, so `gpal report` checks claims on it)."""
    configs = [TrialConfig("parabola", "gpal", "1", seed=k, n0=3, fit=CHEAP_FIT) for k in (0, 1)]
    surface = make_surface(5, noise="none", name="parabola")
    return small_database(tmp_path_factory.mktemp("parabola_db"), surface, configs)[0]


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One complete `snakemake -j2` run of the tiny config, shared by every pipeline test
    module (test_pipeline, test_interruption, test_determinism, ...) and built once per
    session, however many pytest-xdist workers need it: never modify it."""
    from workflow_runs import built_once, copy_workflow, snakemake

    return built_once(
        tmp_path_factory, "tiny_j2", lambda folder: snakemake(copy_workflow(folder), "-j2")
    )


@pytest.fixture
def good_trace(tmp_path: Path, tiny_trace: tuple[Surface, TrialConfig, pd.DataFrame]) -> Path:
    """The tiny trial's trace as ``traces/good.parquet`` (models from its 3rd sample on),
    its surface as ``surfaces/tiny.parquet``, both under ``tmp_path``."""
    from gpal.traces.storage import write_surface, write_trace

    surface, config, trace = tiny_trace
    path = tmp_path / "traces" / "good.parquet"
    meta = {**config.as_dict(), "surface_info": surface.describe()}  # as `gpal trial` does
    write_trace(trace, path, meta, trace.attrs.get("final_posterior"))
    write_surface(surface, tmp_path / "surfaces" / "tiny.parquet")
    return path


#: Modules that build end-to-end runs of their own, minutes each: sent to the workers
#: first, so that no worker starts one when the rest of the suite is done.
LONGEST_MODULES = ("test_slurm.py", "test_reference.py", "test_followup.py")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The longest modules first, then the end-to-end (``pipeline``) tests, then the rest,
    each group in collection order (kept by the workers: ``--no-loadscope-reorder``)."""
    items.sort(
        key=lambda item: (
            item.path.name not in LONGEST_MODULES,
            item.get_closest_marker("pipeline") is None,
        )
    )
