"""The full-grid benchmark: a fresh clone's `snakemake -j2`, timed from an empty results folder.

``gpal bench grid`` clones the repository's HEAD into a temporary folder, runs the
default pipeline there (or with extra Snakemake arguments, e.g. a ``--configfile``),
and records the wall time with the commit, the fit mode and the trial count that the
run's database holds (in the run's results folder: ``results`` unless the config's
``results_dir`` says otherwise, e.g. ``results/followup``). The record (JSON) is what
the speed report and the README's speed blocks are generated from, so every published
grid time names its commit and its machine: the CPU model, the cores and a calibration
figure measured before the run (:mod:`gpal.benchmarks.machine`), by which a reader
scales the time to another machine.

It also records the CPU time of Snakemake's own process, apart from its jobs (the
scheduler's cost per job), and the trial loops' share of the run's CPU time (the
database's ``trials.loop_cpu_seconds``, summed). Snakemake runs under a few lines of
Python that write that process's ``getrusage(RUSAGE_SELF)`` to a file when it exits
(:data:`OWN_CPU_WRAPPER`), so any commit's workflow can be measured, whatever its code.
"""

from __future__ import annotations

import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path

import duckdb
import yaml

from gpal.benchmarks.machine import busy_cpu_seconds, describe, machine_text
from gpal.data.raw import MIRROR_ENV
from gpal.files import write_text


class GridBenchError(RuntimeError):
    """The benchmark could not run; the message names the step and what to do."""


def _git(repo: Path, *args: str) -> str:
    done = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise GridBenchError(f"git {' '.join(args)} failed in {repo}: {done.stderr.strip()}")
    return done.stdout.strip()


#: Runs ``snakemake ARGS`` in this Python (``python -c WRAPPER FILE ARGS``) and writes the
#: CPU seconds (user + system) of Snakemake's own process, without its jobs, to FILE.
OWN_CPU_WRAPPER = """
import atexit, resource, runpy, sys
out = sys.argv.pop(1)
def record():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    with open(out, "w") as f:
        f.write(str(usage.ru_utime + usage.ru_stime))
atexit.register(record)
sys.argv = ["snakemake", *sys.argv[1:]]
runpy.run_module("snakemake", run_name="__main__")
"""
#: Snakemake's progress line, e.g. "192 of 220 steps (87%) done".
_STEPS_DONE = re.compile(r"(\d+) of (\d+) steps? \(\d+%\) done")


def jobs_done(log: str) -> int:
    """The number of jobs Snakemake's log says it finished (its last progress line)."""
    counts = _STEPS_DONE.findall(log)
    return int(counts[-1][0]) if counts else 0


def loop_cpu_seconds(con: duckdb.DuckDBPyConnection) -> float | None:
    """CPU seconds of every trial's loop in a run's database (None where its trials
    table does not record them)."""
    try:
        return con.execute("SELECT sum(loop_cpu_seconds) FROM trials").fetchone()[0]
    except duckdb.Error:
        return None


def children_cpu_seconds() -> float:
    """CPU seconds used by this process's reaped descendants."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def mirror_for(repo: Path) -> str | None:
    """The raw-data mirror as an absolute path: GPAL_RAW_MIRROR, else the config's
    ``raw_mirror`` resolved against the repository (a clone elsewhere cannot resolve it)."""
    if os.environ.get(MIRROR_ENV):
        return str(Path(os.environ[MIRROR_ENV]).resolve())
    config = yaml.safe_load((repo / "workflow" / "config.yaml").read_text())
    mirror = config.get("raw_mirror") or ""
    return str((repo / mirror).resolve()) if mirror else None


def run(
    repo: Path,
    jobs: int,
    extra: Sequence[str],
    keep: Path | None = None,
    results_dir: str = "results",
) -> dict:
    """Clone HEAD, run ``snakemake -j{jobs} {extra}`` there, and return the record; the
    run's database is read from ``results_dir`` of the clone."""
    repo = repo.resolve()
    commit = _git(repo, "rev-parse", "HEAD")
    dirty = bool(_git(repo, "status", "--porcelain", "--untracked-files=no"))
    work = Path(tempfile.mkdtemp(prefix="gpal-grid-"))
    clone = work / "gpal"
    try:
        _git(repo, "clone", "--quiet", str(repo), str(clone))
        env = {**os.environ, "PYTHONPATH": str(clone / "src")}  # the clone's code, not ours
        mirror = mirror_for(repo)
        if mirror:
            env["GPAL_RAW_MIRROR"] = mirror
        command = ["snakemake", f"-j{jobs}", *extra]
        machine = describe(calibrate=True)  # before the run, on the same quiet cores
        print(
            f"bench grid: {' '.join(command)} in a clone of {commit[:10]} on "
            f"{machine_text(machine)}",
            file=sys.stderr,
        )
        scheduler_cpu = work / "snakemake_cpu_seconds"
        wrapped = [sys.executable, "-c", OWN_CPU_WRAPPER, str(scheduler_cpu), *command[1:]]
        busy_before, own_before = busy_cpu_seconds(), children_cpu_seconds()
        started = time.perf_counter()
        done = subprocess.run(wrapped, cwd=clone, env=env, capture_output=True, text=True)
        seconds = time.perf_counter() - started
        busy_after, own_cpu = busy_cpu_seconds(), children_cpu_seconds() - own_before
        other_cpu = None if busy_before is None else max(0.0, busy_after - busy_before - own_cpu)
        if done.returncode != 0:
            tail = " | ".join(done.stderr.strip().splitlines()[-3:])
            raise GridBenchError(f"snakemake failed after {seconds:.0f} s: {tail}")
        database = clone / results_dir / "gpal.duckdb"
        if not database.is_file():
            raise GridBenchError(
                f"the run wrote no {results_dir}/gpal.duckdb: pass the config's results_dir "
                "with --results-dir"
            )
        with duckdb.connect(str(database), read_only=True) as con:
            trials = con.execute("SELECT count(*) FROM trials").fetchone()[0]
            modes = con.execute("SELECT DISTINCT fit_mode FROM trials ORDER BY 1").fetchall()
            loops = loop_cpu_seconds(con)
        snakemake_cpu = float(scheduler_cpu.read_text()) if scheduler_cpu.is_file() else None
        jobs_run = jobs_done(done.stderr)
        record = {
            "seconds": round(seconds, 1),
            "commit": commit[:10] + ("+uncommitted" if dirty else ""),
            "fit_mode": ", ".join(mode for (mode,) in modes),
            "trials": int(trials),
            "command": " ".join(command),
            "results_dir": results_dir,
            "cores": os.cpu_count(),
            "machine": machine,
            "cpu_seconds": round(own_cpu, 1),
            "jobs": jobs_run,
            "snakemake_cpu_seconds": None if snakemake_cpu is None else round(snakemake_cpu, 1),
            "snakemake_cpu_seconds_per_job": (
                round(snakemake_cpu / jobs_run, 3) if snakemake_cpu and jobs_run else None
            ),
            "other_cpu_seconds": None if other_cpu is None else round(other_cpu, 1),
            "loop_cpu_seconds": None if loops is None else round(loops, 1),
            "loop_share": None if loops is None or not own_cpu else round(loops / own_cpu, 3),
            "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        }
        if keep is not None:
            shutil.copytree(clone / results_dir, keep, dirs_exist_ok=True)
        return record
    finally:
        shutil.rmtree(work, ignore_errors=True)


def write_record(record: dict, out: Path) -> None:
    """The record as JSON, written atomically."""
    write_text(out, json.dumps(record, indent=2) + "\n")


def sharing_text(record: dict) -> str:
    """How much of the machine other processes took during the run, in words."""
    other = record.get("other_cpu_seconds")
    if other is None:
        return "CPU use of other processes not measured"
    share = other / (record["seconds"] * record["cores"])
    if share < 0.02:
        return f"other processes used {other:.0f} CPU s ({share:.0%} of the cores): idle"
    return (
        f"other processes used {other:.0f} CPU s ({share:.0%} of the cores), "
        "so this is an upper bound"
    )


def machine_of(record: dict) -> str:
    """The record's machine in words (a record from before machines were recorded
    names its cores only)."""
    if "machine" in record:
        return machine_text(record["machine"])
    return f"{record['cores']} cores, CPU model not recorded"


def readme_lines(record: dict) -> list[str]:
    """The README's speed block, from a record."""
    return [
        f"`{record['command']}` from an empty `{record.get('results_dir', 'results')}/` in a "
        "fresh clone: "
        f"**{record['seconds']:.0f} s** ({record['seconds'] / 60:.1f} min) for "
        f"{record['trials']} trials, GP fit mode {record['fit_mode']}, on "
        f"{machine_of(record)}; {sharing_text(record)} (commit {record['commit']}, "
        f"{record['date']}; `gpal bench grid`).",
    ]
