"""The study on a real Slurm cluster through snakemake-executor-plugin-slurm (issue: scale out).

A module fixture brings up the single-node localhost cluster of ``.ci/slurm-up``
(installing slurm-wlm and munge with apt-get if needed) and always stops it with
``.ci/slurm-down``. The real Snakefile then runs once, in a fresh copy, with
``--profile workflow/profiles/slurm``, on the tiny config cut to two lunar trials
(``tests/config/tiny_two_trials.yaml``: every rule of a study, raw inputs included); its
trials must equal the same trials of the local ``snakemake -j2`` run (``tiny_run``)
exactly.

Skipped, with the reason, when not root, without apt-get, or with GPAL_SKIP_SLURM set.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest
import yaml
from workflow_runs import (
    REPO,
    TWO_TRIALS,
    TWO_TRIALS_RESULTS,
    TWO_TRIALS_SURFACE,
    copy_workflow,
    metrics_of,
    shared_mirror,
    snakemake,
    trace_digest,
)

from gpal.config import plan

pytestmark = [pytest.mark.slurm, pytest.mark.pipeline]

PROFILE = "workflow/profiles/slurm"
SUBMITTED = re.compile(r"Job (\d+) has been submitted with SLURM jobid (\d+) \(log: (\S+)\)\.")
#: a job block of Snakemake's output: "rule trial_gpal:" (remote) or "localrule all:"
JOB_BLOCK = re.compile(r"^(local)?rule (\w+):$", re.M)
KEYS = ["surface", "strategy", "horizon", "seed"]


def tell(request: pytest.FixtureRequest, message: str) -> None:
    """Show a timing in the test session's output, even with output capture on."""
    capture = request.config.pluginmanager.getplugin("capturemanager")
    reporter = request.config.pluginmanager.getplugin("terminalreporter")
    if capture is None or reporter is None:
        return
    with capture.global_and_fixture_disabled():
        reporter.write_line(f"\n[test_slurm] {message}")


def skip_reason() -> str | None:
    """Why the Slurm cluster cannot be brought up here, or None."""
    if os.environ.get("GPAL_SKIP_SLURM"):
        return "GPAL_SKIP_SLURM is set"
    if os.geteuid() != 0:
        return "not root: .ci/slurm-up installs slurm-wlm/munge and starts the daemons"
    if shutil.which("apt-get") is None:
        return "no apt-get: .ci/slurm-up installs slurm-wlm/munge from Debian packages"
    return None


@pytest.fixture(scope="module")
def slurm_cluster(request) -> Iterator[float]:
    """A running localhost Slurm cluster; yields the seconds `.ci/slurm-up` took."""
    reason = skip_reason()
    if reason:
        pytest.skip(reason)
    try:
        start = time.monotonic()
        up = subprocess.run(
            ["bash", str(REPO / ".ci" / "slurm-up")],
            capture_output=True,
            text=True,
            timeout=300,
        )
        seconds = time.monotonic() - start
        assert up.returncode == 0, f".ci/slurm-up failed:\n{up.stdout[-3000:]}\n{up.stderr}"
        tell(request, f".ci/slurm-up: {seconds:.1f} s")
        yield seconds
    finally:
        subprocess.run(
            ["bash", str(REPO / ".ci" / "slurm-down")],
            capture_output=True,
            text=True,
            timeout=120,
        )


def test_every_job_of_the_default_grid_fits_the_local_node(tmp_path):
    """Dry run of the paper's grid with the profile: each job fits one 2-CPU node."""
    workdir = copy_workflow(tmp_path)
    out = snakemake(workdir, "--profile", PROFILE, "-n", configfile=None).stdout
    jobs = re.findall(r"^rule (\w+):\n((?:    .*\n)*?)    resources: (.*)$", out, re.M)
    assert sum(rule.startswith("trial_") for rule, _, _ in jobs) == 192
    partition = os.environ.get("GPAL_SLURM_PARTITION") or "debug"
    config = yaml.safe_load((REPO / "workflow" / "config.yaml").read_text())
    for rule, block, line in jobs:
        resources = dict(item.split("=", 1) for item in line.split(", "))
        assert int(resources["cpus_per_task"]) == 1, (rule, line)
        assert 1000 <= int(resources["mem_mb"]) <= 2000, (rule, line)
        assert resources["slurm_partition"] == partition, (rule, line)
        minutes = int(resources["runtime"])
        trial = rule.startswith("trial_")
        paper = trial and plan.fit_mode(config, rule.removeprefix("trial_")) == "paper"
        if paper and "surface=townsend" in block:
            # 1301 samples with a fresh paper-mode fit at each: hours
            assert minutes >= 8 * 60, (rule, block, line)
        else:
            assert 10 <= minutes <= 60, (rule, line)


@dataclass
class SlurmRun:
    workdir: Path
    output: str  # Snakemake's stdout + stderr
    seconds: float
    submitted: dict[int, tuple[str, Path]]  # Slurm job id -> (Snakemake job id, Slurm log)


@pytest.fixture(scope="module")
def slurm_run(slurm_cluster, tmp_path_factory, request) -> SlurmRun:
    """The tiny config's two lunar trials, every job submitted to Slurm by the executor
    plugin."""
    workdir = copy_workflow(tmp_path_factory.mktemp("tiny_slurm"))
    start = time.monotonic()
    result = snakemake(
        workdir,
        "--profile",
        PROFILE,
        # the plugin's minimum (MinJobAge=600 of .ci/slurm-up keeps squeue usable)
        "--slurm-init-seconds-before-status-checks",
        "1",
        "--slurm-keep-successful-logs",
        configfile=TWO_TRIALS,
        timeout=600,
    )
    seconds = time.monotonic() - start
    tell(request, f"two lunar trials of the tiny config through Slurm: {seconds:.1f} s")
    output = result.stdout + result.stderr
    submitted = {
        int(slurm_id): (job_id, Path(log)) for job_id, slurm_id, log in SUBMITTED.findall(output)
    }
    return SlurmRun(workdir, output, seconds, submitted)


def test_every_remote_job_went_through_slurm(slurm_run):
    blocks = JOB_BLOCK.findall(slurm_run.output)
    remote = [rule for local, rule in blocks if not local]
    local = [rule for local, rule in blocks if local]
    assert "all" in local  # the target rule runs no command, so it stays local
    rules = ("obtain_raw", "derive_dem", "grid_surface", "trial_gpal", "trial_spiral")
    rules += ("check_traces", "build_database", "plot_examples", "write_reproduction")
    assert len(slurm_run.submitted) == len(remote) >= len(rules)
    for rule in rules:
        assert rule in remote
    for slurm_id, (_job, log) in slurm_run.submitted.items():
        # .snakemake/slurm_logs/rule_<rule>/<wildcards>/<slurm job id>.log, kept on success
        assert log.is_relative_to(slurm_run.workdir / ".snakemake" / "slurm_logs"), log
        assert log.name == f"{slurm_id}.log" and log.is_file(), log
        assert "--executor slurm-jobstep" in log.read_text(), log


def test_slurm_recorded_every_job_as_completed(slurm_run):
    """squeue still lists finished jobs (MinJobAge=600): each one COMPLETED."""
    ids = sorted(slurm_run.submitted)
    squeue = subprocess.run(
        [
            "squeue",
            "--states=all",
            "--noheader",
            "--jobs",
            ",".join(map(str, ids)),
            "--format=%i|%T|%k",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    states = {}
    for line in squeue.stdout.splitlines():
        job_id, state, comment = line.split("|")
        states[int(job_id)] = state
        assert comment.startswith("rule_"), line  # the plugin's comment: rule_<rule>_...
    assert states == dict.fromkeys(ids, "COMPLETED")


def test_jobs_ran_in_the_submitting_environment(slurm_run):
    """sbatch --export=ALL: each job ran this interpreter's Snakemake, `gpal` on its PATH."""
    snakemake_main = importlib.util.find_spec("snakemake.__main__").origin
    for _job, log in slurm_run.submitted.values():
        text = log.read_text()
        assert f"Command: {snakemake_main} " in text, log
        assert re.search(
            r"^Shell command: (OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 )?gpal ", text, re.M
        )
        assert "Finished jobid: 0" in text, log  # the job step's own report of success


def test_obtain_raw_read_the_mirror_inside_a_slurm_job(slurm_run):
    logs = sorted((slurm_run.workdir / TWO_TRIALS_RESULTS / "logs" / "obtain_raw").glob("*.log"))
    assert [log.name for log in logs] == [
        "Shoemaker_250mLAMP-OnOffRatio.tif.log",
        "height_rg.png.log",
    ]
    for log in logs:
        text = log.read_text()
        assert "sha256 ok" in text and f"from {shared_mirror()}/" in text, text
    rule_logs = slurm_run.workdir / ".snakemake" / "slurm_logs" / "rule_obtain_raw"
    assert len(list(rule_logs.rglob("*.log"))) == 2


def test_slurm_results_equal_the_local_run(slurm_run, request):
    # the session's local `snakemake -j2` run, only once the Slurm run exists (a session
    # fixture named in the signature would be set up first, even when Slurm is skipped)
    tiny_run = request.getfixturevalue("tiny_run")
    slurm = metrics_of(slurm_run.workdir, TWO_TRIALS_RESULTS)
    local = metrics_of(tiny_run, surface=TWO_TRIALS_SURFACE)
    local = local[local.set_index(KEYS).index.isin(slurm.set_index(KEYS).index)]
    local = local.reset_index(drop=True)
    trials = [log for _job, log in slurm_run.submitted.values() if "rule_trial_" in str(log)]
    assert len(slurm) == len(local) == len(trials) == 2
    # the horizon ENUM holds the horizons of the run's own config
    slurm["horizon"], local["horizon"] = slurm.horizon.astype(str), local.horizon.astype(str)
    pd.testing.assert_frame_equal(slurm, local, check_exact=True)
    remote = trace_digest(slurm_run.workdir, TWO_TRIALS_RESULTS)
    local_traces = trace_digest(tiny_run, surface=TWO_TRIALS_SURFACE)
    assert len(remote) == 2 and remote == {path: local_traces[path] for path in remote}
