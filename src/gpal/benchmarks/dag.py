"""How long Snakemake takes to plan a study of N trials: the measurement behind
:data:`gpal.config.plan.MAX_TRIALS` (docs/troubleshooting.md, "How many trials one run holds").

For each size N, a copy of the workflow (``Snakefile`` and ``workflow/``) in a temporary
folder plans N trials on the cheapest surface (N seeds of ``spiral`` at horizon 1 on
``parabola``, every other strategy switched off) with ``snakemake -n --quiet``: a dry run,
so the time is that of reading the workflow and building the DAG, which every run of
that study pays before its first job. Per size it records the wall time, the CPU time of
the Snakemake process and its peak resident memory (``ru_maxrss`` from ``os.wait4``),
and the other processes' share of the machine meanwhile (a shared machine slows the
wall time), and writes a Markdown table and a CSV::

    gpal bench dag --out results/benchmarks/dag.md [--sizes 500 1000 2000 5000]
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from gpal.benchmarks.machine import busy_cpu_seconds, describe, machine_text
from gpal.benchmarks.process import ProcessFailedError, run_measured
from gpal.files import write_texts
from gpal.studies.pages import markdown_table

#: The study sizes planned by default: around and beyond the cap.
SIZES = (500, 1000, 2000, 5000, 10000)


def study_config(trials: int, results_dir: str) -> str:
    """A config of ``trials`` trials: seeds of one cheap strategy on the cheapest surface."""
    return (
        f"results_dir: {results_dir}\n"
        "surfaces: [parabola]\n"
        "strategies:\n"
        f'  spiral: {{horizons: ["1"], seeds: {trials}}}\n'
        '  boustrophedon: {horizons: ["1"], seeds: 0}\n'
        '  gpal: {horizons: ["1"], seeds: 0}\n'
    )


def plan_once(workflow: Path, trials: int) -> dict[str, float | int]:
    """Time one ``snakemake -n --quiet`` of a ``trials``-trial study in ``workflow``."""
    config = workflow / f"dag_{trials}.yaml"
    config.write_text(study_config(trials, f"results/dag_{trials}"))
    command = [sys.executable, "-m", "snakemake", "-n", "--quiet", "--configfile", config.name]
    busy = busy_cpu_seconds() or 0.0
    try:
        measured = run_measured(command, cwd=workflow)
    except ProcessFailedError as err:
        raise RuntimeError(f"snakemake -n of {trials} trials: {err}") from None
    wall, cpu = measured.wall_seconds, measured.cpu_seconds
    others = max(0.0, (busy_cpu_seconds() or 0.0) - busy - cpu)
    return {
        "trials": trials,
        "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "peak_mib": round(measured.peak_rss_mb),
        "other_cpu_share": round(others / (wall * (os.cpu_count() or 1)), 2),
    }


def run(repo: Path, out: Path, sizes: Sequence[int] = SIZES) -> pd.DataFrame:
    """Plan each size once, smallest first, on a copy of ``repo``'s workflow; write the
    table (``out``, Markdown) and its CSV beside it, and return the table."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="gpal-dag-") as folder:
        workflow = Path(folder)
        shutil.copy2(repo / "Snakefile", workflow / "Snakefile")
        shutil.copytree(repo / "workflow", workflow / "workflow")
        for trials in sorted(sizes):
            rows.append(plan_once(workflow, trials))
    table = pd.DataFrame(rows)
    machine = machine_text(describe())
    text = (
        "# Planning time of a study: `snakemake -n --quiet`, N trials\n\n"
        f"{machine}; `other_cpu_share`: the other processes' share of the cores meanwhile "
        "(the wall time is an upper bound when it is high).\n\n"
        + markdown_table(table, compact=True)
        + "\n"
    )
    write_texts({out: text, out.with_suffix(".csv"): table.to_csv(index=False)})
    return table
