"""End-to-end runs of the real Snakefile on the tiny config (issue: the pipeline)."""

from __future__ import annotations

import re
import shlex
import shutil
import textwrap
from pathlib import Path

import pytest
import yaml
from workflow_runs import (
    REPO,
    TINY,
    TINY_RESULTS,
    copy_workflow,
    query,
    run_gpal,
    snakemake,
    stderr_lines,
)

pytestmark = pytest.mark.pipeline


def expected_trials(config_paths: list[Path]) -> int:
    """Trials the merged config asks for: surfaces x sum over strategies of horizons x seeds."""
    from gpal.config.plan import with_declared_horizons
    from gpal.strategies import REGISTRY

    merged: dict = {}
    for path in config_paths:
        _merge(merged, yaml.safe_load(path.read_text()))
    strategies = with_declared_horizons(merged["strategies"], REGISTRY)
    per_surface = sum(len(s["horizons"]) * s["seeds"] for s in strategies.values())
    return len(merged["surfaces"]) * per_surface


def _merge(base: dict, update: dict) -> None:
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _merge(base[key], value)
        else:
            base[key] = value


def job_counts(dry_run_stdout: str) -> dict[str, int]:
    """The 'Job stats' table of a dry run as {rule: count}."""
    counts = {}
    for line in dry_run_stdout.splitlines():
        match = re.match(r"^(\w+)\s+(\d+)$", line.strip())
        if match and match.group(1) != "total":
            counts[match.group(1)] = int(match.group(2))
    return counts


def test_default_config_lists_the_paper_grid(tmp_path):
    workdir = copy_workflow(tmp_path)
    counts = job_counts(snakemake(workdir, "-n", configfile=None).stdout)
    trials = {rule: n for rule, n in counts.items() if rule.startswith("trial_")}
    assert trials == {"trial_spiral": 36, "trial_boustrophedon": 48, "trial_gpal": 108}
    assert sum(trials.values()) == 192


def test_jump_config_lists_only_gpal_jump(tmp_path):
    workdir = copy_workflow(tmp_path)
    out = snakemake(workdir, "-n", configfile="workflow/config_jump.yaml").stdout
    trials = {rule: n for rule, n in job_counts(out).items() if rule.startswith("trial_")}
    assert trials == {"trial_gpal_jump": 6 * 7 * 6}


def test_tiny_run_builds_database_tables_and_figures(tiny_run):
    n_trials = expected_trials([REPO / "workflow/config.yaml", REPO / TINY])
    metrics = query(tiny_run, "SELECT * FROM metrics")
    assert len(metrics) == n_trials
    assert not metrics.duplicated(["surface", "strategy", "horizon", "seed"]).any()
    assert set(metrics.strategy) == {"spiral", "boustrophedon", "gpal", "gpal_jump"}
    trials = query(tiny_run, "SELECT count(*) AS n FROM trials")
    assert int(trials.n[0]) == n_trials
    summary = query(tiny_run, "SELECT * FROM summary")
    assert int(summary.trials.sum()) == n_trials
    rows = query(tiny_run, "SELECT count(*) AS n FROM traces")
    assert int(rows.n[0]) == int(metrics.samples_total.sum())
    for name in ("summary.csv", "summary.md"):
        assert (tiny_run / TINY_RESULTS / "tables" / name).stat().st_size > 0
    figures = sorted(p.name for p in (tiny_run / TINY_RESULTS / "figures").glob("*.png"))
    assert "surfaces.png" in figures
    for surface in ("parabola_noisy", "lunar_3km"):
        assert f"{surface}_boxplots.png" in figures
        for strategy in ("spiral", "boustrophedon", "gpal", "gpal_jump"):
            assert f"{surface}_{strategy}_example.png" in figures
    for log in (tiny_run / TINY_RESULTS / "logs").rglob("*.log"):
        assert "Traceback" not in log.read_text(), log


def _readme_queries() -> tuple[list[str], list[list[str]]]:
    """The README's ```sql blocks and its `gpal query` command lines (under "Querying")."""
    readme = (REPO / "README.md").read_text()
    blocks = re.findall(r"```sql\n(.*?)```", readme, re.S)
    section = readme.split("## Querying results", 1)[1].split("\n## ", 1)[0]
    commands = [
        shlex.split(line, comments=True)
        for block in re.findall(r"```bash\n(.*?)```", section, re.S)
        for line in block.splitlines()
        if line.startswith("gpal query")
    ]
    return blocks, commands


def test_readme_queries_run_as_printed(tiny_run, tmp_path):
    """Every ```sql block through `gpal query --file` and every printed `gpal query` line, in
    a folder whose results/ is the run's (the run itself stays untouched); the --database
    line, and a count of the traces, from a folder outside it."""
    blocks, commands = _readme_queries()
    assert len(blocks) >= 3 and len(commands) >= 4
    here, elsewhere = tmp_path / "run", tmp_path / "elsewhere"
    here.mkdir()
    elsewhere.mkdir()
    (here / "results").symlink_to(tiny_run / TINY_RESULTS)
    for sql in blocks:
        assert len(query(tiny_run, sql)) > 0, sql
        (here / "q.sql").write_text(sql)
        result = run_gpal("query", "--file", "q.sql", cwd=here)
        assert result.returncode == 0 and not result.stdout.endswith("(0 rows)\n"), sql
    (here / "q.sql").write_text(blocks[0])
    database = str(tiny_run / TINY_RESULTS / "gpal.duckdb")
    for command in commands:
        cwd = here
        if "--database" in command:
            command[command.index("--database") + 1] = database
            cwd = elsewhere
        result = run_gpal(*command[1:], cwd=cwd)
        assert result.returncode == 0, (command, result.stderr)
    result = run_gpal("query", "--database", database, "SELECT count(*) FROM traces", cwd=elsewhere)
    assert result.returncode == 0, result.stderr
    traces = query(tiny_run, "SELECT count(*) AS n FROM traces").n[0]
    assert int(result.stdout.splitlines()[2]) == int(traces)


def test_second_run_has_nothing_to_do(tiny_run):
    out = snakemake(tiny_run, "-j2", "-n").stdout
    assert "Nothing to be done" in out


def test_changing_one_strategy_reruns_only_its_trials(tiny_run, tmp_path):
    """Another setting for one strategy is another study, refused in the study's folder
    (gpal.config.study_record); once its record is removed, as the refusal says, only that
    strategy's trials are planned again."""
    workdir = tmp_path / "run"
    shutil.copytree(tiny_run, workdir, symlinks=True)  # the shared run stays untouched
    override = tmp_path / "override.yaml"
    override.write_text("strategies:\n  gpal_jump:\n    fit: {warm_iterations: 7}\n")
    args = ("-n", "--configfile", TINY, str(override))
    refused = snakemake(workdir, *args, configfile=None, check=False)
    assert refused.returncode == 1 and "strategy_fit.gpal_jump.warm_iterations" in refused.stderr
    (workdir / TINY_RESULTS / "study.json").unlink()
    result = snakemake(workdir, *args, configfile=None)
    trials = {r: n for r, n in job_counts(result.stdout).items() if r.startswith("trial_")}
    assert trials == {"trial_gpal_jump": 2}  # 1 horizon x 1 seed x 2 surfaces


TOY_POLICY = '''
"""Toy strategy for the extension test: the lowest-index unvisited cell in the horizon."""

import numpy as np

from gpal.strategies import JumpToTarget, SciencePolicy, StepView, register


class LowestIndex(SciencePolicy):
    """Score a cell by minus its index: the lowest-index cell scores highest."""

    def score(self, view: StepView, cells: np.ndarray) -> np.ndarray:
        return -cells.astype(float)


@register("toy", horizons=("2",))
class LowestIndexFirst(LowestIndex, JumpToTarget):
    """Go to the unvisited cell of lowest index within the horizon, else the nearest one."""
'''

TOY_RULE = """
use rule trial_template as trial_toy with:
    output:
        trace=trace_pattern("toy"),
    log:
        trial_log("toy"),
    params:
        strategy="toy",
        settings=trial_settings("toy"),
        fit=trial_fit_mode("toy"),
        plugin=strategy_plugin("workflow/strategies/toy.py"),
"""


def add_toy(workdir: Path, policy: str = TOY_POLICY) -> None:
    """The toy strategy's policy file and rule file in a workflow copy (README 'Adding a
    strategy'), the config line left to the test."""
    (workdir / "workflow" / "strategies").mkdir()
    (workdir / "workflow" / "strategies" / "toy.py").write_text(policy)
    (workdir / "workflow" / "rules" / "strategies" / "toy.smk").write_text(TOY_RULE)


def test_new_strategy_is_one_rule_file_policy_and_config_line(tmp_path):
    workdir = copy_workflow(tmp_path)
    add_toy(workdir)
    config = workdir / "workflow" / "config.yaml"
    text = config.read_text().replace(
        "strategies:\n", 'strategies:\n  toy: {horizons: ["2"], seeds: 2}\n', 1
    )
    config.write_text(text)
    only_toy = workdir / "only_toy.yaml"  # keep the run short: toy on one surface
    only_toy.write_text(
        textwrap.dedent(
            """
            surfaces: [lunar_3km]
            strategies:
              spiral: {seeds: 0}
              boustrophedon: {seeds: 0}
              gpal: {seeds: 0}
            """
        )
    )
    snakemake(workdir, "-j2", "--configfile", TINY, str(only_toy), configfile=None)
    metrics = query(workdir, "SELECT * FROM metrics WHERE strategy = 'toy'")
    assert sorted(metrics.seed) == [0, 1]
    summary = query(workdir, "SELECT * FROM summary WHERE strategy = 'toy'")
    assert summary.trials.tolist() == [2]
    assert (workdir / TINY_RESULTS / "figures" / "lunar_3km_toy_example.png").exists()


#: A toy policy slow to start: half a second at its first decision, then the lowest
#: unvisited cell.
SLOW_TOY_POLICY = """
import time

import numpy as np

from gpal.strategies import StepView, register


@register("toy", horizons=("2",))
class SlowStart:
    science_driven = False

    def __init__(self, grid, horizon):
        pass

    def next_cell(self, view: StepView) -> int | None:
        if not view.visited.any():
            time.sleep(0.5)
        free = np.flatnonzero(~view.visited)
        return int(free[0]) if free.size else None
"""


def test_the_configured_plugin_step_limit_reaches_the_trial(tmp_path: Path) -> None:
    """Config `plugin_step_seconds` is the limit of a plugin strategy's trials: 0.2 s stops
    the toy that takes half a second at its first decision, with the one line in the
    trial's log and no trace; a limit beyond a day is refused before any job, in one
    line. (`gpal trial --step-seconds 0` letting the same toy run: tests/test_strategies.py.)"""
    workdir = copy_workflow(tmp_path)
    add_toy(workdir, SLOW_TOY_POLICY)
    toy = 'strategies:\n  toy: {horizons: ["2"], seeds: 1}\n'
    (workdir / "limit.yaml").write_text(f"plugin_step_seconds: 0.2\n{toy}")
    trace = f"{TINY_RESULTS}/traces/surface=parabola_noisy/strategy=toy/horizon=2/seed=0.parquet"
    args = ("-j1", trace, "--configfile", TINY)
    run = snakemake(workdir, *args, "limit.yaml", configfile=None, check=False)
    assert run.returncode != 0 and not (workdir / trace).exists(), run.stderr[-2000:]
    log = workdir / TINY_RESULTS / "logs" / "trial_toy" / "parabola_noisy_h2_s0.log"
    assert log.read_text().splitlines() == [
        "gpal: error: strategy toy (plugin file workflow/strategies/toy.py) took more than "
        "0.2 s to choose a cell at step 0: fix the strategy (or raise plugin_step_seconds)"
    ]
    (workdir / "too_long.yaml").write_text(f"plugin_step_seconds: 100000\n{toy}")
    refused = snakemake(
        workdir, "-n", "--configfile", TINY, "too_long.yaml", configfile=None, check=False
    )
    assert refused.returncode != 0
    assert stderr_lines(refused.stderr) == [
        "config: plugin_step_seconds 100000 is not a number of seconds in [0, 86400]: give "
        "e.g. 60, or 0 for no limit"
    ]
