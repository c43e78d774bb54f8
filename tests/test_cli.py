"""The `gpal` command line: one-line argument errors (in process, ``gpal.cli.main``) and
tiny trials, plugins and the version (the real command, as a subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from workflow_runs import gpal_in_process, run_gpal

from gpal.data.grid import Grid
from gpal.data.surfaces import Surface
from gpal.gp.schedule import DEFAULT_MODE
from gpal.traces.storage import read_metadata, read_trace, write_surface

BASE = {"--surface": "parabola", "--strategy": "gpal", "--horizon": "1", "--seed": "0"}

BAD = {
    "unknown strategy": ({"--strategy": "zigzag"}, ["zigzag", "gpal_jump", "spiral"]),
    "unknown surface": ({"--surface": "mars"}, ["mars", "parabola", "townsend", "lunar_6km"]),
    "horizon 0": ({"--horizon": "0"}, ["horizon 0", "positive integer"]),
    "global spiral": (
        {"--strategy": "spiral", "--horizon": "global"},
        ["global", "spiral", "positive integer"],
    ),
    "negative seed": ({"--seed": "-1"}, ["seed -1", ">= 0"]),
    "non-integer seed": ({"--seed": "two"}, ["--seed", "int"]),
    "budget 1.5": ({"--settings-json": '{"budget_fraction": 1.5}'}, ["1.5", "(0, 1]"]),
    "budget not a number": (
        {"--settings-json": '{"budget_fraction": "half"}'},
        ["budget_fraction", "number"],
    ),
    "unknown settings key": (
        {"--settings-json": '{"budget": 0.5}'},
        ["budget", "budget_fraction", "n0", "variance_stop"],
    ),
    "bad fit key": ({"--settings-json": '{"fit": {"epochs": 3}}'}, ["iterations", "lr"]),
    "invalid json": ({"--settings-json": "{budget"}, ["not valid JSON"]),
    "bad fit mode": ({"--fit": "slow"}, ["slow", "paper", "fast"]),
    "unknown stopping rule": ({"--stop": "never"}, ["never", "mean_change", "variance_ratio"]),
    "stopping threshold 0": (
        {
            "--stop": "mean_change",
            "--settings-json": '{"stopping": {"mean_change": {"threshold": 0}}}',
        },
        ["stopping.mean_change.threshold", "0"],
    ),
    "unknown stopping parameter": (
        {"--settings-json": '{"stop": "loo_settle", "stopping": {"loo_settle": {"limit": 1}}}'},
        ["'limit'", "band_fraction, window"],
    ),
    "contradicting stop": (
        {"--stop": "mean_change", "--settings-json": '{"stop": "loo_settle"}'},
        ["--stop mean_change contradicts stop 'loo_settle'"],
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_arguments_fail_with_one_line_and_no_output(tmp_path: Path, case: str) -> None:
    overrides, expected = BAD[case]
    args = {**BASE, **overrides, "--out": str(tmp_path / "out" / "trace.parquet")}
    result = gpal_in_process("trial", *[x for kv in args.items() for x in kv], cwd=tmp_path)
    assert result.returncode != 0
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    for text in expected:
        assert text in lines[0], (text, lines[0])
    assert "Traceback" not in result.stderr
    assert list(tmp_path.rglob("*")) == []  # not even the output folder


def test_tiny_trial_runs_and_reports_progress(tmp_path: Path) -> None:
    grid = Grid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 5))
    surface = Surface(
        "tiny", grid, grid.coords[:, 0] ** 2 + grid.coords[:, 1] ** 2, "gaussian", 0.02
    )
    surface_file = tmp_path / "tiny.parquet"
    write_surface(surface, surface_file)
    out = tmp_path / "traces" / "tiny_gpal_1_0.parquet"
    settings = {"n0": 3, "budget_fraction": 0.4, "fit": {"iterations": 5}}
    result = run_gpal(
        "trial", "--surface", "tiny", "--surface-file", str(surface_file),
        "--strategy", "gpal", "--horizon", "1", "--seed", "0",
        "--settings-json", json.dumps(settings), "--out", str(out),
        cwd=tmp_path,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    lines = result.stderr.splitlines()
    progress = [line for line in lines if "samples (" in line]
    assert len(progress) == 10  # one line per 10 % of the 10-sample budget
    assert progress[0].startswith("tiny/gpal/h=1/seed=0: 1/10 samples (10%)")
    assert progress[-1].startswith("tiny/gpal/h=1/seed=0: 10/10 samples (100%)")
    assert lines[-1] == f"tiny/gpal/h=1/seed=0: wrote 10 rows to {out}"
    trace = read_trace(out)
    assert len(trace) == 10 and trace["cell"].nunique() == 10
    assert trace["rmse_true"].notna().sum() == 8  # models from n0 = 3 samples on
    config = read_metadata(out)["gpal.trial_config"]
    assert (
        config["n0"] == 3
        and config["fit"]["iterations"] == 5
        and config["fit"]["mode"] == DEFAULT_MODE  # the pipeline's, when none is named
    )
    assert sorted(p.name for p in out.parent.iterdir()) == [out.name]


PLUGIN = '''
from gpal.strategies import JumpToTarget, Variance, register


@register("cli_plugin_jump", horizons=("2",))
class PluginJump(Variance, JumpToTarget):
    """gpal_jump's rule under another name."""
'''


def test_a_plugin_strategy_runs_a_trial_whose_trace_passes_check_traces(tmp_path: Path) -> None:
    """`--plugin FILE` registers the file's strategy for `gpal trial`, which runs it."""
    grid = Grid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 5))
    surface_file = tmp_path / "tiny.parquet"
    write_surface(Surface("tiny", grid, grid.coords[:, 0] ** 2, "none", 0.0), surface_file)
    plugin = tmp_path / "my_strategy.py"
    plugin.write_text(PLUGIN)
    out = tmp_path / "trace.parquet"
    settings = {"n0": 3, "budget_fraction": 0.4, "fit": {"iterations": 5}}
    result = run_gpal(
        "trial", "--plugin", str(plugin), "--surface", "tiny", "--surface-file", str(surface_file),
        "--strategy", "cli_plugin_jump", "--horizon", "2", "--seed", "0",
        "--settings-json", json.dumps(settings), "--out", str(out),
        cwd=tmp_path,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert read_metadata(out)["gpal.trial_config"]["strategy"] == "cli_plugin_jump"
    checked = run_gpal("check-traces", str(out), cwd=tmp_path)
    assert checked.returncode == 0, checked.stderr
    without = run_gpal(
        "trial", "--surface", "tiny", "--surface-file", str(surface_file),
        "--strategy", "cli_plugin_jump", "--horizon", "2", "--seed", "0", "--out", str(out),
        cwd=tmp_path,
    )  # fmt: skip
    assert without.returncode != 0 and "cli_plugin_jump" in without.stderr


def test_a_stopping_rule_ends_a_trial_early_and_the_trace_says_why(tmp_path: Path) -> None:
    grid = Grid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 5))
    surface = Surface("tiny", grid, grid.coords[:, 0] ** 2, "gaussian", 0.02)
    surface_file = tmp_path / "tiny.parquet"
    write_surface(surface, surface_file)
    out = tmp_path / "trace.parquet"
    settings = {"n0": 3, "budget_fraction": 0.8, "fit": {"iterations": 5},
                "stopping": {"variance_ratio": {"threshold": 0.99}}}  # fmt: skip
    result = run_gpal(
        "trial", "--surface", "tiny", "--surface-file", str(surface_file),
        "--strategy", "gpal", "--horizon", "1", "--seed", "0", "--stop", "variance_ratio",
        "--settings-json", json.dumps(settings), "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    trace = read_trace(out)
    assert len(trace) < 20 and trace.stop_reason.iloc[-1] == "rule:variance_ratio"
    config = read_metadata(out)["gpal.trial_config"]
    assert config["stop"] == "variance_ratio" and config["stopping"] == settings["stopping"]


def test_version_names_the_package_version(tmp_path) -> None:
    from gpal import __version__

    done = run_gpal("--version", cwd=tmp_path)
    assert done.returncode == 0 and done.stdout.strip() == f"gpal {__version__}"


def test_gpal_trial_takes_the_pipelines_fit_mode_and_says_which(tmp_path) -> None:
    from gpal.gp.schedule import DEFAULT_MODE
    from gpal.traces.storage import read_metadata

    out = tmp_path / "t.parquet"
    done = run_gpal(
        "trial", "--surface", "parabola", "--strategy", "gpal", "--horizon", "1", "--seed", "0",
        "--settings-json", '{"budget_samples": 12}', "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    first = next(line for line in done.stderr.splitlines() if "samples (" in line)
    assert first.endswith(f", fit mode {DEFAULT_MODE}")
    assert read_metadata(out)["gpal.trial_config"]["fit"]["mode"] == DEFAULT_MODE == "fast"


def test_building_the_command_line_imports_no_torch_or_matplotlib() -> None:
    """Every `gpal` command builds the whole parser first: a subcommand's parser that
    imports torch or matplotlib (seconds) would slow every command, `gpal query` too."""
    code = (
        "import sys, gpal.cli; gpal.cli.build_parser(); "
        "print(sorted(m for m in ('torch', 'gpytorch', 'matplotlib') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]", done.stdout
