"""What study a results folder holds: a run with other trial settings, or fewer trials
than the folder's study, is refused; one that adds trials extends it."""

from __future__ import annotations

from pathlib import Path

import pytest

from gpal.config.study_record import RECORD, folder_problem, read_record, study_record, write_record

CONFIG = {
    "trial": {"base_seed": 0, "n0": 10, "budget_fraction": 0.5, "fit": {"mode": "fast"}},
    "noise_model": "gaussian",
    "stopping": {"stop": None, "rules": {}},
    "strategies": {"gpal": {"horizons": ["1"], "seeds": 2}},
}
TRIALS = [
    "surface=a/strategy=gpal/horizon=1/seed=0.parquet",
    "surface=a/strategy=gpal/horizon=1/seed=1.parquet",
]


def _study(folder: Path) -> None:
    write_record(folder, study_record(CONFIG, TRIALS))


def test_a_folder_without_a_record_takes_any_study(tmp_path: Path) -> None:
    assert folder_problem(tmp_path, study_record(CONFIG, TRIALS)) is None


def test_a_folder_without_a_record_but_with_traces_the_run_does_not_plan_is_refused(
    tmp_path: Path,
) -> None:
    """Traces but no record (a study nobody recorded): a run that plans all of them may
    write there; one that plans fewer is refused, naming a trace it would drop."""
    for trial in TRIALS:
        (tmp_path / "traces" / trial).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "traces" / trial).write_bytes(b"")
    assert folder_problem(tmp_path, study_record(CONFIG, TRIALS)) is None
    problem = folder_problem(tmp_path, study_record(CONFIG, TRIALS[:1]))
    assert problem == (
        f"{tmp_path}/ holds 2 traces and no study record (study.json); this config does not "
        f"plan 1 of them (e.g. {TRIALS[1]}), which its database and figures would lose: give "
        "this config its own results_dir (or --config results_dir=results/NAME), or remove "
        f"{tmp_path / 'traces'} to let it replace them"
    )


def test_the_same_study_and_a_larger_one_may_write(tmp_path: Path) -> None:
    _study(tmp_path)
    assert folder_problem(tmp_path, study_record(CONFIG, TRIALS)) is None
    more = [*TRIALS, "surface=b/strategy=gpal/horizon=1/seed=0.parquet"]
    assert folder_problem(tmp_path, study_record(CONFIG, more)) is None


def test_other_trial_settings_are_refused_naming_the_setting(tmp_path: Path) -> None:
    _study(tmp_path)
    short = CONFIG | {"trial": CONFIG["trial"] | {"budget_fraction": 0.12}}
    problem = folder_problem(tmp_path, study_record(short, TRIALS))
    assert problem is not None and "\n" not in problem
    assert "trial.budget_fraction is 0.5 there, 0.12 here" in problem
    assert "its own results_dir" in problem and str(tmp_path / RECORD) in problem
    paper = CONFIG | {
        "strategies": {"gpal": {"horizons": ["1"], "seeds": 2, "fit": {"mode": "paper"}}}
    }
    assert "strategy_fit.gpal.mode is None there, 'paper' here" in folder_problem(
        tmp_path, study_record(paper, TRIALS)
    )


def test_fewer_trials_than_the_folders_study_are_refused(tmp_path: Path) -> None:
    _study(tmp_path)
    problem = folder_problem(tmp_path, study_record(CONFIG, TRIALS[:1]))
    assert "holds a study of 2 trials and this config plans 1 of them" in problem
    # the way out removes the traces too, so that following it is one step
    assert f"remove {tmp_path / RECORD} and {tmp_path / 'traces'} to let it" in problem
    assert TRIALS[1] in problem


def test_a_record_that_is_not_one_is_named(tmp_path: Path) -> None:
    (tmp_path / RECORD).write_text("{not json")
    with pytest.raises(ValueError, match=f"{tmp_path / RECORD} is not a study record"):
        read_record(tmp_path)


def test_a_config_that_leaves_the_fit_mode_to_the_default_is_the_same_study(
    tmp_path: Path,
) -> None:
    """The default config names no fit mode: its record is that of the default mode, so
    a folder recorded with the mode named explicitly takes it, and another mode does not."""
    from gpal.gp.schedule import DEFAULT_MODE, MODES

    named = {**CONFIG, "trial": {**CONFIG["trial"], "fit": {"mode": DEFAULT_MODE}}}
    unnamed = {**CONFIG, "trial": {**CONFIG["trial"], "fit": {}}}
    write_record(tmp_path, study_record(named, TRIALS))
    assert folder_problem(tmp_path, study_record(unnamed, TRIALS)) is None
    other = next(mode for mode in MODES if mode != DEFAULT_MODE)
    changed = {**CONFIG, "trial": {**CONFIG["trial"], "fit": {"mode": other}}}
    problem = folder_problem(tmp_path, study_record(changed, TRIALS))
    assert problem is not None and f"trial.fit.mode is {DEFAULT_MODE!r} there" in problem
