"""What a trial process costs outside its trial loop, against the cost of its imports.

Every trial is a process of its own (one Snakemake job), so whatever a ``gpal trial``
does besides the loop is paid once per trial, every trial of a study. In one
run, each command :data:`REPEATS` times, this measures the CPU seconds (user + system,
the process and its children, from ``os.wait4``) of:

- ``imports``: ``python -c "import torch, gpytorch"``, the floor no trial avoids;
- ``trial``: a real ``gpal trial`` (:data:`TRIAL`: fast mode, as the pipeline runs it),
  and, from its trace, the CPU seconds of its loop (``gpal.timing.cpu_seconds``:
  :func:`gpal.trial.simulate.run_trial`); ``outside`` is the difference.

It also lists the import time of the trial's modules by top-level package (``python -X
importtime``, each module's own time summed over its package), to show where the time
outside the loop goes. The target is
``outside <= imports + TARGET_SECONDS``. Writes a Markdown page and its JSON::

    gpal bench startup --out results/benchmarks/startup.md
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import pyarrow.parquet as pq

from gpal.benchmarks.machine import describe, machine_text
from gpal.benchmarks.process import run_measured
from gpal.benchmarks.speed_analysis import import_seconds
from gpal.files import write_texts

REPEATS = 3
#: The trial: what one pipeline job runs, on the smallest surface, one torch thread.
TRIAL = ("--surface", "parabola", "--strategy", "gpal", "--horizon", "1", "--seed", "0")
#: A trial process may spend this much more than the imports outside its loop (target).
TARGET_SECONDS = 0.3
#: Imports shown in the breakdown: those of at least this many milliseconds.
SHOWN_MS = 20.0
#: The modules a `gpal trial` process imports before its loop starts.
TRIAL_MODULES = "gpal.cli, gpal.cli.trial, gpal.trial.simulate, gpal.traces.storage"


def import_breakdown(env: dict[str, str]) -> dict[str, float]:
    """Import milliseconds of the trial's modules by top-level package, largest first,
    those of at least :data:`SHOWN_MS` (:func:`gpal.benchmarks.speed_analysis.import_seconds`
    of a ``python -X importtime`` run)."""
    done = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", f"import {TRIAL_MODULES}"],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    milliseconds = {name: 1e3 * seconds for name, seconds in import_seconds(done.stderr).items()}
    return {name: ms for name, ms in milliseconds.items() if ms >= SHOWN_MS}


def run(out: Path, surface_file: Path | None = None, repeats: int = REPEATS) -> dict:
    """Measure the imports and the trial ``repeats`` times each, interleaved; write ``out``
    (Markdown) and its JSON beside it, and return the record."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    imports, totals, loops = [], [], []
    with tempfile.TemporaryDirectory(prefix="gpal-startup-") as folder:
        trace = Path(folder) / "trace.parquet"
        trial = [sys.executable, "-m", "gpal.cli", "trial", *TRIAL, "--out", str(trace)]
        if surface_file is not None:
            trial += ["--surface-file", str(surface_file)]
        for _ in range(repeats):
            baseline = [sys.executable, "-c", "import torch, gpytorch"]
            imports.append(run_measured(baseline, env=env).cpu_seconds)
            totals.append(run_measured(trial, env=env).cpu_seconds)
            timing = json.loads(pq.read_schema(trace).metadata[b"gpal.timing"])
            loops.append(float(timing["cpu_seconds"]))
        breakdown = import_breakdown(env)
    outside = [total - loop for total, loop in zip(totals, loops, strict=True)]
    record = {
        "machine": describe(),
        "trial": " ".join(TRIAL) + " (fast mode)",
        "repeats": repeats,
        "imports_cpu_seconds": imports,
        "trial_cpu_seconds": totals,
        "loop_cpu_seconds": loops,
        "outside_cpu_seconds": outside,
        "median": {
            "imports": statistics.median(imports),
            "trial": statistics.median(totals),
            "loop": statistics.median(loops),
            "outside": statistics.median(outside),
        },
        "target_seconds": TARGET_SECONDS,
        "imports_ms": breakdown,
    }
    median = record["median"]
    record["met"] = median["outside"] <= median["imports"] + TARGET_SECONDS
    write_texts(
        {out: markdown(record), out.with_suffix(".json"): json.dumps(record, indent=1) + "\n"}
    )
    return record


def markdown(record: dict) -> str:
    """The record as a page: the medians, the target, each run and the import breakdown."""
    median = record["median"]
    rows = "\n".join(
        f"| {i + 1} | {a:.2f} | {t:.2f} | {loop:.2f} | {o:.2f} |"
        for i, (a, t, loop, o) in enumerate(
            zip(
                record["imports_cpu_seconds"], record["trial_cpu_seconds"],
                record["loop_cpu_seconds"], record["outside_cpu_seconds"], strict=True,
            )
        )
    )  # fmt: skip
    imports = "\n".join(f"| `{name}` | {ms:.0f} |" for name, ms in record["imports_ms"].items())
    verdict = "met" if record["met"] else "NOT met"
    return (
        "# A trial process outside its loop\n\n"
        f"{machine_text(record['machine'])}; `gpal trial {record['trial']}`; CPU seconds "
        "of each process and its children (`gpal bench startup`).\n\n"
        f"Medians: imports (`import torch, gpytorch`) {median['imports']:.2f} s, trial "
        f"{median['trial']:.2f} s, of which its loop {median['loop']:.2f} s, so "
        f"{median['outside']:.2f} s outside it. Target: outside <= imports + "
        f"{record['target_seconds']} s = {median['imports'] + record['target_seconds']:.2f} s: "
        f"**{verdict}**.\n\n"
        "| run | imports | trial | loop | outside |\n|---|---|---|---|---|\n"
        f"{rows}\n\n"
        f"## Import time of the trial's modules by package (ms, at least {SHOWN_MS:.0f})\n\n"
        f"| package | ms |\n|---|---|\n{imports}\n"
    )
