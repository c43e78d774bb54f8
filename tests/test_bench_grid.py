"""`gpal bench grid`: a fresh clone's pipeline, timed, with the record the README shows."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from workflow_runs import TWO_TRIALS, TWO_TRIALS_RESULTS, copy_workflow, snakemake_env

from gpal.benchmarks.grid import jobs_done, readme_lines
from gpal.benchmarks.machine import busy_cpu_seconds
from gpal.studies.readme_blocks import replace_block


def _repository(path: Path) -> Path:
    """A git repository holding the workflow (the code comes from the installed package)."""
    copy_workflow(path)
    for command in (
        ["git", "init", "-q"],
        ["git", "add", "-A"],
        ["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "workflow"],
    ):
        subprocess.run(command, cwd=path, check=True)
    return path


def _bench(repo: Path, out: Path, *args: str) -> subprocess.CompletedProcess[str]:
    gpal = [sys.executable, "-m", "gpal.cli"]
    return subprocess.run(
        [*gpal, "bench", "grid", "--repo", str(repo), "--out", str(out), *args],
        capture_output=True,
        text=True,
        env=snakemake_env(),
        timeout=900,
    )


@pytest.mark.pipeline
def test_bench_grid_records_time_commit_mode_and_trials_of_a_clean_clone(tmp_path: Path) -> None:
    repo = _repository(tmp_path / "repo")
    readme = tmp_path / "README.md"
    readme.write_text("# x\n<!-- speed:start -->\n- old\n<!-- speed:end -->\nend\n")
    out = tmp_path / "grid.json"
    done = _bench(
        repo, out, "--update-readme", str(readme), "--results-dir", TWO_TRIALS_RESULTS,
        "--", "--configfile", *TWO_TRIALS,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    record = json.loads(out.read_text())
    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, check=True
    ).stdout
    assert record["commit"] == commit[:10]
    assert record["fit_mode"] == "fast"  # what tiny.yaml sets, read back from the database
    assert record["trials"] == 2  # tiny_two_trials.yaml: one spiral, one gpal trial
    assert record["seconds"] > 0 and "--configfile" in record["command"]
    assert record["cpu_seconds"] > 0  # the run's own process tree, trials included
    assert record["other_cpu_seconds"] >= 0
    # the machine, calibrated before the run, and Snakemake's own CPU apart from its jobs
    machine = record["machine"]
    assert machine["cpu_model"] and machine["cores"] >= 1 and machine["calibration_seconds"] > 0
    assert record["jobs"] >= 2  # the two trials, at least
    assert 0 < record["loop_cpu_seconds"] < record["cpu_seconds"]
    share = record["loop_cpu_seconds"] / record["cpu_seconds"]
    assert record["loop_share"] == pytest.approx(share, abs=0.01)
    assert 0 < record["snakemake_cpu_seconds"] < record["cpu_seconds"]
    # per job from the unrounded CPU seconds; the record rounds them to 0.1 s
    per_job = record["snakemake_cpu_seconds"] / record["jobs"]
    rounding = 0.05 / record["jobs"] + 0.0005
    assert record["snakemake_cpu_seconds_per_job"] == pytest.approx(per_job, abs=rounding)
    assert not (repo / "results").exists()  # the run happened in a clone
    text = readme.read_text()
    assert "- old" not in text and f"**{record['seconds']:.0f} s**" in text
    assert machine["cpu_model"] in text and "calibration" in text
    assert text.endswith("<!-- speed:end -->\nend\n")


@pytest.mark.pipeline
def test_bench_grid_failure_is_one_line_and_writes_no_record(tmp_path: Path) -> None:
    repo = _repository(tmp_path / "repo")
    out = tmp_path / "grid.json"
    done = _bench(repo, out, "--", "--configfile", "no/such/config.yaml")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith("gpal: error: snakemake failed")
    assert not out.exists()


def test_readme_block_names_command_time_mode_and_commit(tmp_path: Path) -> None:
    record = {"seconds": 587.4, "commit": "abc", "fit_mode": "fast", "trials": 192,
              "command": "snakemake -j2", "cores": 2, "date": "2026-12-16 05:00 UTC",
              "other_cpu_seconds": 11.0}  # fmt: skip
    (line,) = readme_lines(record)
    assert "`snakemake -j2`" in line and "**587 s**" in line and "192 trials" in line
    assert "fit mode fast" in line and "commit abc" in line
    assert "other processes used 11 CPU s (1% of the cores): idle" in line
    (shared,) = readme_lines(record | {"other_cpu_seconds": 587.4})
    assert "(50% of the cores), so this is an upper bound" in shared
    (unknown,) = readme_lines({k: v for k, v in record.items() if k != "other_cpu_seconds"})
    assert "CPU use of other processes not measured" in unknown
    assert "2 cores, CPU model not recorded" in line  # a record from before machines
    machine = {"cpu_model": "AMD EPYC", "cores": 2, "calibration_seconds": 0.0712,
               "calibration": "torch Cholesky + cholesky_inverse, n = 1000"}  # fmt: skip
    (named,) = readme_lines(record | {"machine": machine})
    assert "on AMD EPYC, 2 cores (calibration 0.0712 s: torch Cholesky" in named
    readme = tmp_path / "R.md"
    readme.write_text("<!-- speed:start -->\n<!-- speed:end -->\n")
    replace_block(readme, "speed", [line])
    assert readme.read_text() == f"<!-- speed:start -->\n- {line}\n<!-- speed:end -->\n"


def test_jobs_done_reads_the_last_progress_line_of_the_log() -> None:
    log = "Select jobs\n1 of 3 steps (33%) done\n...\n3 of 3 steps (100%) done\nComplete log"
    assert jobs_done(log) == 3
    assert jobs_done("1 of 1 step (100%) done\n") == 1
    assert jobs_done("Nothing to be done.\n") == 0


def test_busy_cpu_seconds_grows_while_this_process_computes() -> None:
    before = busy_cpu_seconds()
    assert before is not None and before > 0
    sum(i * i for i in range(3_000_000))  # about 0.2 s of CPU
    assert busy_cpu_seconds() > before
