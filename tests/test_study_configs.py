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


def planned_paths(dry_run_stdout: str) -> list[str]:
    """Every output and log path of every job a dry run plans."""
    paths = []
    for line in dry_run_stdout.splitlines():
        match = re.match(r"^\s+(output|log): (.*)$", line)
        if match:
            paths += [p.strip() for p in match.group(2).split(",")]
    return paths


def outside(paths: list[str], results: str) -> list[str]:
    """The paths neither under ``results`` nor under the shared data/ folder."""
    return [p for p in paths if not p.startswith((f"{results}/", "data/"))]


@pytest.mark.parametrize(
    ("configs", "results"),
    [
        ((TINY,), "results/tiny"),
        (("workflow/config_jump.yaml",), "results/jump"),
        ((TINY, "elsewhere.yaml"), "studies/tiny"),
    ],
    ids=["tiny", "config_jump", "any folder"],
)
def test_every_rule_writes_into_the_configs_results_folder(
    tmp_path: Path, configs: tuple[str, ...], results: str
) -> None:
    workdir = copy_workflow(tmp_path / "run")
    (workdir / "elsewhere.yaml").write_text(f"results_dir: {results}\n")
    targets = ["all", "fast_vs_paper", "animations"]
    out = snakemake(workdir, "-n", *targets, "--configfile", *configs, configfile=None)
    paths = planned_paths(out.stdout)
    assert any(p.endswith(f"{results}/gpal.duckdb.receipt.json") for p in paths), out.stdout[-2000:]
    assert len(paths) > 50 and outside(paths, results) == []


def test_every_figure_a_run_plans_is_in_the_configs_figure_format(tmp_path: Path) -> None:
    """figures.format names the suffix of every figure of every target (the animations stay
    GIF), and each command that names its own figure files is given it."""
    workdir = copy_workflow(tmp_path / "run")
    (workdir / "svg.yaml").write_text("figures: {format: svg}\n")
    targets = ["all", "fast_vs_paper", "speed", "stopping", "followup", "animations"]
    configs = ("--configfile", TINY, "svg.yaml")
    out = snakemake(workdir, "-n", "-p", *targets, *configs, configfile=None)
    figures = {
        path
        for path in map(Path, planned_paths(out.stdout))
        if path.suffix in (".png", ".pdf", ".svg", ".gif") and path.parts[0] == "results"
    }
    animations = {path for path in figures if path.parent.name == "animations"}
    assert animations and {path.suffix for path in animations} == {".gif"}
    assert {path.suffix for path in figures - animations} == {".svg"}, sorted(figures)
    assert {
        "surfaces.svg", "parabola_noisy_boxplots.svg", "lunar_3km_gpal_example.svg",
        "parabola_noisy_learning_curves.svg", "lunar_3km_followup_curves.svg",
        "stopping_lag_excess.svg", "fast_vs_paper_cells.svg", "fast_vs_paper_shadow.svg",
        "speed_townsend_steps.svg",
    } <= {path.name for path in figures}  # fmt: skip
    named_by_command = (
        "gpal report --database results/tiny/gpal.duckdb",  # rule write_reproduction
        "gpal bench compare-fit-modes",
        "gpal bench speed",
    )
    for command in named_by_command:
        lines = [line for line in out.stdout.splitlines() if command in line]
        assert lines and all("--figure-format svg" in line for line in lines), command


@pytest.mark.parametrize("folder", ["/tmp/abs", "../up", "a/../b", "results/", "./results"])
def test_a_results_folder_outside_the_repository_is_refused(tmp_path: Path, folder: str) -> None:
    workdir = copy_workflow(tmp_path / "run")
    (workdir / "bad.yaml").write_text(f"results_dir: {json.dumps(folder)}\n")
    done = snakemake(workdir, "-n", configfile="bad.yaml", check=False)
    assert done.returncode == 1
    assert done.stderr.strip().splitlines()[-1].startswith("config: results_dir:")


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_a_study_beside_another_leaves_its_folder_alone_and_a_clash_is_refused(
    tiny_run: Path, tmp_path: Path
) -> None:
    """Beside the finished tiny run (results/tiny/), a second study in results/ (one
    science-blind trial, every rule of `all`) leaves every file of the tiny run
    byte-identical, and afterwards neither study plans a job. A run that would write
    other trial settings, or fewer trials, into a study's folder is refused in one line
    before any job; its own results_dir is accepted."""
    import shutil

    workdir = tmp_path / "run"
    shutil.copytree(tiny_run, workdir, symlinks=True)
    tiny = workdir / "results" / "tiny"
    before = _files(tiny)
    assert json.loads((tiny / "study.json").read_text())["trials"]
    (workdir / "other.yaml").write_text(
        "results_dir: results\nsurfaces: [parabola_noisy]\n"
        "strategies:\n  spiral: {horizons: ['2'], seeds: 1}\n  boustrophedon: {seeds: 0}\n"
        "  gpal: {seeds: 0}\n  gpal_jump: {seeds: 0}\n"
    )
    other = ("--configfile", TINY, "other.yaml")
    snakemake(workdir, "-j2", *other, configfile=None)
    assert _files(tiny) == before
    for configs in ((TINY,), (TINY, "other.yaml")):
        dry = snakemake(workdir, "-n", "--configfile", *configs, configfile=None)
        assert "Nothing to be done" in dry.stdout + dry.stderr, configs

    (workdir / "short.yaml").write_text("trial: {budget_fraction: 0.2}\n")
    (workdir / "fewer.yaml").write_text("strategies: {gpal: {seeds: 1}}\n")
    refusals = {
        "short.yaml": "results/tiny/ holds another study's results (trial.budget_fraction is "
        "0.12 there, 0.2 here)",
        "fewer.yaml": "results/tiny/ holds a study of",
    }
    for extra, expected in refusals.items():
        done = snakemake(workdir, "-n", "--configfile", TINY, extra, configfile=None, check=False)
        last = done.stderr.strip().splitlines()[-1]
        assert done.returncode == 1 and last.startswith(f"config: {expected}"), done.stderr
        assert "--config results_dir=results/NAME" in last
    own = snakemake(
        workdir, "-n", "--configfile", TINY, "short.yaml", "--config", "results_dir=results/short",
        configfile=None,
    )  # fmt: skip
    assert "results/short/gpal.duckdb" in own.stdout
    assert _files(tiny) == before and not (workdir / "results" / "short").exists()


def test_a_strategys_own_paper_fit_gets_a_paper_trials_cluster_run_time(tmp_path: Path) -> None:
    """sbatch -t follows each strategy's own fit mode: gpal set to paper on Townsend asks
    for gpal.config.plan.trial_runtime's paper estimate, the fast spiral for the fast one."""
    from gpal.config import plan
    from gpal.data.surfaces import load_catalog

    workdir = copy_workflow(tmp_path / "run")
    (workdir / "paper_gpal.yaml").write_text(
        "results_dir: results/paper_gpal\nsurfaces: [townsend]\nstrategies:\n"
        "  gpal: {horizons: ['1'], seeds: 1, fit: {mode: paper}}\n"
        "  spiral: {horizons: ['2'], seeds: 1}\n  boustrophedon: {seeds: 0}\n"
    )
    out = snakemake(workdir, "-n", "--configfile", "paper_gpal.yaml", configfile=None).stdout
    runtimes = dict(re.findall(r"rule (trial_\w+):.*?runtime=(\d+)", out, re.S))
    budget = plan.surface_budget({"trial": {"budget_fraction": 0.5}}, load_catalog(), "townsend")
    assert runtimes == {
        "trial_gpal": str(plan.trial_runtime(budget, "paper")),
        "trial_spiral": str(plan.trial_runtime(budget, "fast")),
    }, out[-3000:]
