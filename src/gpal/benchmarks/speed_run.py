"""How fast are the fit modes? Trial timings, time per step, and peak memory per job.

Every trial runs as its own ``gpal trial`` subprocess (one at a time, one BLAS thread,
exactly what a Snakemake job runs), so its wall time and peak resident memory are
those of a real job: the peak RSS comes from ``os.wait4``, i.e. the kernel's
``ru_maxrss`` of that one child. Measured:

(a) the parabola gpal horizon-3 trial in ``paper`` and ``fast`` mode, with the speed-up
    of the trial loop (sum of the trace's ``step_seconds``) and of the whole process;
(b) the full-grid wall time is *not* measured here: the pipeline measures it and can
    pass it in with ``--grid-seconds FILE`` (a JSON object with ``seconds`` or a bare
    number); without that file the report says "not measured";
(c) time per step against the number of samples for one long townsend gpal trial in
    fast mode: a table (per block of samples) and a PNG;
(d) peak RSS of every trial job above;
(e) an equivalence check of the fast mode's machinery: the same parabola trial in fast
    mode with ``dense_until`` beyond the budget, i.e. refitting at every sample like
    paper mode but through the closed-form gradient and the exact posterior update; its
    path must be the paper path and its RMSE curve the paper curve (to rounding);
(f) where the fast trial's process time goes outside its loop: the same trial once more
    under ``python -X importtime``, its import time summed per top-level package.

Writes ``speed.md`` and ``speed.json`` (and the figure ``speed_townsend_steps``, in the
format ``--figure-format`` names) into ``--out-dir``. Usage::

    gpal bench speed --out-dir results/benchmarks [--grid-seconds FILE] [--figure-format svg]

This module runs the trials and writes the files; :mod:`speed_analysis` turns the
measurements into the numbers, :mod:`speed_report` into Markdown, and
:func:`gpal.validation.figures.plot_step_times` draws the figure.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd

from gpal.benchmarks.machine import describe
from gpal.benchmarks.process import run_measured
from gpal.benchmarks.speed_analysis import (
    TrialRun,
    equivalence,
    import_seconds,
    read_grid_seconds,
    step_table,
    targets,
)
from gpal.benchmarks.speed_report import markdown
from gpal.figures.formats import DEFAULT_FORMAT
from gpal.files import write_text
from gpal.validation.figures import plot_step_times

#: fast-mode settings that refit at every sample: ``dense_until`` beyond any budget
EVERY_STEP = {"fit": {"dense_until": 10**9}}
EVERY_STEP_LABEL = "fast, refit every step"


@dataclass(frozen=True)
class TrialJob:
    """One benchmark trial: the ``gpal trial`` a Snakemake job runs (gpal strategy).

    ``settings`` go to ``--settings-json``; ``label`` names the fit in the report."""

    surface: str
    horizon: str
    fit: str
    seed: int = 0
    settings: dict | None = None
    label: str | None = None

    def command(self, out: Path, python_flags: Sequence[str] = ()) -> list[str]:
        """The command line, for this interpreter (``python_flags`` go before ``-m``)."""
        command = [
            sys.executable, *python_flags, "-m", "gpal.cli", "trial", "--surface", self.surface,
            "--strategy", "gpal", "--horizon", self.horizon, "--seed", str(self.seed),
            "--fit", self.fit, "--out", str(out),
        ]  # fmt: skip
        if self.settings:
            command += ["--settings-json", json.dumps(self.settings)]
        return command


def import_profile(job: TrialJob, out: Path) -> dict[str, float]:
    """(f): the import time per package of one run of ``job`` under ``-X importtime``."""
    command = job.command(out, python_flags=("-X", "importtime"))
    child = subprocess.run(command, capture_output=True, text=True, check=False)
    if child.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed: {child.stderr.strip()[-500:]}")
    return import_seconds(child.stderr)


def run_trial_job(job: TrialJob, out: Path) -> tuple[TrialRun, pd.DataFrame]:
    """Run one trial as a child process and measure it (wall clock and ``ru_maxrss``)."""
    measured = run_measured(job.command(out))
    from gpal.traces.storage import read_trace

    trace = read_trace(out)
    refit = trace["refit"].fillna(False).astype(bool)
    run = TrialRun(
        surface=job.surface,
        strategy="gpal",
        horizon=job.horizon,
        seed=job.seed,
        fit=job.label or job.fit,
        samples=len(trace),
        refits=int(refit.sum()),
        wall_seconds=measured.wall_seconds,
        trial_seconds=float(trace["step_seconds"].sum()),
        fit_seconds=float(trace["fit_seconds"].fillna(0).sum()),
        refit_seconds=float(trace.loc[refit, "fit_seconds"].sum()),
        peak_rss_mb=measured.peak_rss_mb,
    )
    return run, trace


def environment() -> dict[str, object]:
    """Where and under what load the numbers were taken (the machine may be shared)."""
    import torch

    from gpal.traces.storage import git_commit, library_versions

    return {
        **describe(),
        "torch_threads_in_jobs": 1,
        "load_average_start": list(os.getloadavg()),
        "git_commit": git_commit(),
        "libraries": library_versions(),
        "torch": torch.__version__,
    }


def run(
    out_dir: Path, grid_seconds: Path | None, seed: int = 0, figure_format: str = DEFAULT_FORMAT
) -> dict:
    """Run the benchmark trials one after another and write the report files, the figure
    in ``figure_format`` (the ``grid_seconds`` record is read first, so that a bad one
    fails before any trial)."""
    grid = read_grid_seconds(grid_seconds)
    out_dir.mkdir(parents=True, exist_ok=True)
    report: dict[str, object] = {"environment": environment()}
    with tempfile.TemporaryDirectory(prefix="gpal-speed-") as tmp:
        work = Path(tmp)
        parabola_fast = TrialJob("parabola", "3", "fast", seed)
        paper, paper_trace = run_trial_job(
            TrialJob("parabola", "3", "paper", seed), work / "paper.parquet"
        )
        fast, _ = run_trial_job(parabola_fast, work / "fast.parquet")
        every_step = TrialJob("parabola", "3", "fast", seed, EVERY_STEP, EVERY_STEP_LABEL)
        every, every_trace = run_trial_job(every_step, work / "every.parquet")
        town, trace = run_trial_job(TrialJob("townsend", "3", "fast", seed), work / "town.parquet")
        imports = import_profile(parabola_fast, work / "imports.parquet")
    runs = [paper, fast, every, town]
    table = step_table(trace)
    figure = f"speed_townsend_steps.{figure_format}"
    plot_step_times(trace, out_dir / figure)
    report.update(
        {
            "load_average_end": list(os.getloadavg()),
            "runs": [asdict(r) for r in runs],
            "parabola_speedup_trial_loop": paper.trial_seconds / fast.trial_seconds,
            "parabola_speedup_wall": paper.wall_seconds / fast.wall_seconds,
            "every_step": {
                **equivalence(paper_trace, every_trace),
                "speedup_trial_loop": paper.trial_seconds / every.trial_seconds,
            },
            "townsend_steps": table.to_dict(orient="records"),
            "targets": targets(paper, fast, town, runs),
            "grid": grid,
            "imports": imports,
        }
    )
    write_text(out_dir / "speed.json", json.dumps(report, indent=2, default=float) + "\n")
    write_text(out_dir / "speed.md", markdown(report, table, figure))
    return report
