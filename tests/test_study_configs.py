"""Study configs: a budget per surface reaches each trial, and every study config has
its own results folder that every rule's outputs follow (dry runs of the real Snakefile).
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest
from workflow_runs import TINY, copy_workflow, snakemake

pytestmark = pytest.mark.pipeline


def trial_settings(dry_run_stdout: str) -> dict[str, dict]:
    """The --settings-json of every trial a dry run (-p) prints, by its --out path."""
    found = {}
    for line in dry_run_stdout.splitlines():
        if "gpal trial" not in line or "--settings-json" not in line:
            continue
        words = shlex.split(line.split("gpal trial", 1)[1].split(" 2> ", 1)[0])
        settings = json.loads(words[words.index("--settings-json") + 1])
        found[words[words.index("--out") + 1]] = settings
    return found


def test_surface_budgets_set_the_budget_of_their_surfaces_trials_only(tmp_path: Path) -> None:
    workdir = copy_workflow(tmp_path / "run")
    (workdir / "budgets.yaml").write_text("surface_budgets: {parabola_noisy: 14}\n")
    out = snakemake(workdir, "-n", "-p", "--configfile", TINY, "budgets.yaml", configfile=None)
    settings = trial_settings(out.stdout)
    assert settings, out.stdout[-2000:]
    for path, values in settings.items():
        surface = re.search(r"surface=([a-z0-9_]+)/", path).group(1)
        assert values.get("budget_samples") == (14 if surface == "parabola_noisy" else None), path
    assert {re.search(r"surface=([a-z0-9_]+)/", p).group(1) for p in settings} == {
        "parabola_noisy",
        "lunar_3km",
    }
