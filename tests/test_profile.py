"""The workflow profile (profiles/default): Snakemake reads it by itself, and every key in
it is one of Snakemake's own options with a value Snakemake accepts."""

from __future__ import annotations

from pathlib import Path

import yaml
from snakemake.cli import get_argument_parser
from workflow_runs import REPO, copy_workflow, snakemake

PROFILE = REPO / "profiles" / "default" / "config.yaml"


def test_every_key_of_the_profile_is_a_snakemake_option_it_accepts() -> None:
    settings = yaml.safe_load(PROFILE.read_text())
    assert settings, "the profile sets nothing"
    argv = []
    for key, value in settings.items():
        argv += [f"--{key}", str(value)]
    args = get_argument_parser().parse_args(argv)  # exits (SystemExit) on a bad key or value
    assert args.scheduler == settings["scheduler"]
    assert args.max_jobs_per_timespan.timespan == 5  # seconds


def test_a_run_beside_the_snakefile_reads_the_profile(tmp_path: Path) -> None:
    workdir = copy_workflow(tmp_path / "wf")
    assert (workdir / "profiles" / "default" / "config.yaml").is_file()
    done = snakemake(workdir, "-n", "--quiet")
    assert "Using workflow specific profile profiles/default" in done.stderr
