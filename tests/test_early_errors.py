"""Errors before the work: every check that can be made before a trial (or a run) starts
is made before it, as one line, and nothing is written; the trace layout is versioned."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from workflow_runs import REPO, copy_workflow, gpal_in_process, snakemake

from gpal.config.settings import settings_json_schema
from gpal.database.build import build_database
from gpal.gp.schedule import FitSettings
from gpal.traces.schema import TRACE_SCHEMA_VERSION
from gpal.traces.storage import read_metadata
from gpal.trial.simulate import TrialConfig

TRIAL = ["trial", "--surface", "parabola", "--strategy", "gpal", "--seed", "0"]

CLI_CASES = {
    "horizon with a leading zero": (["--horizon", "03"], ["'03'", "leading zeros"]),
    "horizon with a sign": (["--horizon", "+3"], ["'+3'", "without sign"]),
    "horizon the strategy does not declare": (
        ["--horizon", "2"],
        ["horizon 2 is not a horizon of gpal", "declared horizons 1, 3, global"],
    ),
    "seed beyond the trace's int64": (
        ["--horizon", "3", "--seed", str(2**63)],
        ["64-bit", "< 2^63"],
    ),
    "negative learning rate": (
        ["--horizon", "3", "--settings-json", '{"fit": {"lr": -0.1}}'],
        ["fit.lr", "minimum of 0"],
    ),
    "zero iterations": (
        ["--horizon", "3", "--settings-json", '{"fit": {"iterations": 0}}'],
        ["fit.iterations", "minimum of 1"],
    ),
    "NaN threshold": (
        ["--horizon", "3", "--settings-json", '{"variance_stop": NaN}'],
        ["variance_stop", "not a finite number"],
    ),
    "infinite learning rate": (
        ["--horizon", "3", "--settings-json", '{"fit": {"lr": Infinity}}'],
        ["fit.lr", "not a finite number"],
    ),
}


@pytest.mark.parametrize("case", list(CLI_CASES), ids=list(CLI_CASES))
def test_trial_settings_are_checked_before_the_trial(tmp_path: Path, case: str) -> None:
    args, needles = CLI_CASES[case]
    out = tmp_path / "t.parquet"
    argv = [*TRIAL, *args, "--out", str(out)]
    if argv.count("--seed") == 2:  # the case gives its own seed
        i = argv.index("--seed")
        del argv[i : i + 2]
    done = gpal_in_process(*argv, cwd=tmp_path)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert all(needle in lines[0] for needle in needles), lines[0]
    assert list(tmp_path.iterdir()) == []


def test_an_out_that_is_a_folder_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "traces"
    folder.mkdir()
    done = gpal_in_process(*TRIAL, "--horizon", "3", "--out", str(folder), cwd=tmp_path)
    assert done.returncode == 2
    assert (
        done.stderr.strip() == f"gpal: error: output {folder} is a folder: give --out a file name"
    )
    assert list(folder.iterdir()) == []


CONFIG_CASES = {
    "global horizon for a coverage strategy": (
        'strategies:\n  spiral: {horizons: ["global"], seeds: 1}\n',
        ["strategies.spiral.horizons", "'global' is not a horizon of spiral"],
    ),
    "a horizon the strategy does not declare": (
        'strategies:\n  gpal: {horizons: ["1", "2"], seeds: 1}\n',
        [
            "strategies.gpal.horizons: '2' is not a horizon of gpal",
            "declared horizons 1, 3",
        ],
    ),
    "a validation horizon gpal does not declare": (
        'validation:\n  horizons: ["5"]\n',
        ["validation.horizons: '5' is not a horizon of gpal"],
    ),
    "a surface budget beyond its cells": (
        "surface_budgets: {parabola: 500}\n",
        ["surface_budgets.parabola = 500 exceeds the 441 cells of parabola"],
    ),
    "n0 at a surface budget": (
        "surface_budgets: {lunar_3km: 10}\n",
        ["trial.n0 = 10 is not below the budget of 10 samples on lunar_3km", "surface_budgets"],
    ),
    "n0 at the budget": (
        "trial:\n  n0: 221\n",  # the parabola's budget: ceil(0.5 x 441)
        ["trial.n0 = 221", "budget of 221 samples on parabola"],
    ),
    "no trial left": (
        "strategies:\n"
        + "".join(f'  {s}: {{horizons: ["1"], seeds: 0}}\n' for s in ("spiral", "gpal"))
        + '  boustrophedon: {horizons: ["1"], seeds: 0}\n',
        ["no trial left", "seeds >= 1"],
    ),
    "more trials than a run can hold": (
        'strategies:\n  gpal: {horizons: ["1"], seeds: 20000}\n',
        ["120084 trials", "more than 2000", "split the study"],
    ),
    "NaN in the config": ("trial:\n  budget_fraction: .nan\n", ["budget_fraction", "finite"]),
    "a strategy written twice": (
        "strategies:\n  gpal: {seeds: 1}\n  spiral: {seeds: 1}\n  gpal: {seeds: 3}\n",
        ["bad.yaml line 4", "key 'gpal' appears twice", "keep one"],
    ),
    "surfaces written twice": (
        "surfaces: [parabola]\nsurfaces: [lunar_3km]\n",
        ["bad.yaml line 2", "key 'surfaces' appears twice"],
    ),
    "a figure format gpal does not write": (
        "figures: {format: gif}\n",
        ["figures.format: 'gif' is not one of ['png', 'pdf', 'svg']"],
    ),
}


@pytest.mark.parametrize("case", list(CONFIG_CASES), ids=list(CONFIG_CASES))
def test_config_errors_that_need_two_fields_stop_before_any_job(tmp_path: Path, case: str) -> None:
    text, needles = CONFIG_CASES[case]
    workdir = copy_workflow(tmp_path / "run")
    (workdir / "bad.yaml").write_text(text)
    done = snakemake(workdir, "-n", configfile="bad.yaml", check=False)
    assert done.returncode == 1
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("config: ") and all(needle in last for needle in needles), last
    assert "Job stats" not in done.stdout + done.stderr  # refused before the DAG
    assert not (workdir / "results").exists() and not (workdir / "data").exists()


def test_traces_carry_their_schema_version_and_older_ones_stay_readable(
    good_trace: Path, tmp_path: Path
) -> None:
    assert read_metadata(good_trace)["gpal.trace_schema_version"] == TRACE_SCHEMA_VERSION
    table = pq.read_table(good_trace)
    meta = {k: v for k, v in table.schema.metadata.items() if b"schema_version" not in k}
    old = tmp_path / "traces" / "old.parquet"
    pq.write_table(table.replace_schema_metadata(meta), old)
    assert "gpal.trace_schema_version" not in read_metadata(old)  # as written before
    out = tmp_path / "old.duckdb"
    build_database([old], [tmp_path / "surfaces" / "tiny.parquet"], out)
    assert out.exists()


def test_config_error_is_one_config_line_that_exits_with_status_1() -> None:
    from gpal.config.settings import config_error

    error = config_error("trial.n0 = 300 is not below the budget: lower n0\n  (details)")
    assert isinstance(error, SystemExit)
    assert error.code == "config: trial.n0 = 300 is not below the budget: lower n0"
    assert config_error(ValueError("stopping: bad window")).code == "config: stopping: bad window"
    with pytest.raises(SystemExit) as raised:
        raise config_error("no trial left")
    assert str(raised.value) == "config: no trial left"


def test_the_settings_schema_names_exactly_what_a_trial_takes() -> None:
    """--settings-json's keys come from the schema; they must be TrialConfig's and
    FitSettings' fields, so that neither side can gain a setting the other refuses."""
    schema = settings_json_schema()
    trial_fields = {f.name for f in fields(TrialConfig)} - {
        "surface",
        "strategy",
        "horizon",
        "seed",
    }
    assert set(schema["properties"]) == trial_fields
    assert set(schema["$defs"]["fit"]["properties"]) == {f.name for f in fields(FitSettings)}


def test_a_number_yaml_reads_as_text_is_named_with_the_way_to_write_it() -> None:
    """PyYAML (YAML 1.1) reads `1e-9` as the string '1e-9'; the config check says so and
    how to write the number."""
    import yaml

    from gpal.config.settings import SettingsError, check, config_schema

    config = yaml.safe_load((REPO / "workflow" / "config.yaml").read_text())
    config["trial"] |= yaml.safe_load("variance_stop: 1e-9")
    assert config["trial"]["variance_stop"] == "1e-9"  # what YAML gives
    with pytest.raises(SettingsError) as failure:
        check(config, config_schema())
    assert str(failure.value) == (
        "config: trial.variance_stop: '1e-9' is text, not a number: YAML reads an exponent "
        "without a decimal point as text, write 1.0e-9"
    )


def test_a_config_file_that_is_not_yaml_is_named_with_its_line(tmp_path: Path) -> None:
    from gpal.config.settings import config_file_problem

    config = tmp_path / "bad.yaml"
    config.write_text("results_dir: results/x\nsurfaces: [parabola\ntrial: {n0: 3}\n")
    assert config_file_problem(config) == (
        f"{config} line 3, column 6: not valid YAML (while parsing a flow sequence: expected "
        "',' or ']', but got ':'): fix the syntax there"
    )
    config.write_text("surfaces: [parabola]\nsurfaces: [townsend]\n")
    assert config_file_problem(config) == (
        f"{config} line 2: key 'surfaces' appears twice in one mapping (YAML keeps only the "
        "last): keep one"
    )
    config.write_text("surfaces: [parabola]\n")
    assert config_file_problem(config) is None
