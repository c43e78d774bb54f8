"""The plan a config makes (gpal.config.plan): budgets, fits, trial settings, cluster run times
and the checks that need several fields, on the default study's config."""

from __future__ import annotations

import copy

import pytest
import yaml
from workflow_runs import REPO

from gpal.config import plan
from gpal.data.surfaces import load_catalog
from gpal.strategies import REGISTRY

CATALOG = load_catalog()


@pytest.fixture
def config() -> dict:
    """The default study's config as the workflow fills it (declared horizons)."""
    config = yaml.safe_load((REPO / "workflow" / "config.yaml").read_text())
    config["strategies"] = plan.with_declared_horizons(config["strategies"], REGISTRY)
    return config


def test_a_strategy_without_horizons_takes_the_declared_ones_and_a_list_is_kept() -> None:
    strategies = {"gpal": {"seeds": 2}, "spiral": {"horizons": ["2"], "seeds": 1}, "x": {}}
    filled = plan.with_declared_horizons(strategies, REGISTRY)
    assert filled["gpal"] == {"horizons": ["1", "3", "global"], "seeds": 2}
    assert filled["spiral"] == {"horizons": ["2"], "seeds": 1}
    assert filled["x"] == {}  # unknown: the workflow names its missing rule file
    unknown = {"surfaces": ["parabola"], "strategies": {"toy": {"seeds": 6}}}
    assert plan.trial_count(unknown) == 0  # no traceback before the workflow's message
    assert strategies["gpal"] == {"seeds": 2}  # the config itself is not changed


def test_budgets_come_from_the_fraction_or_the_surfaces_own_entry(config: dict) -> None:
    assert plan.surface_budget(config, CATALOG, "parabola") == 221  # ceil(0.5 x 441)
    config["surface_budgets"] = {"parabola": 50}
    assert plan.surface_budget(config, CATALOG, "parabola") == 50
    assert plan.budget_source(config, "parabola") == "surface_budgets.parabola"
    assert plan.budget_source(config, "townsend") == "budget_fraction 0.5"


def test_a_strategys_own_fit_mode_sets_its_settings_and_its_cluster_run_time(
    config: dict,
) -> None:
    config["strategies"]["gpal"]["fit"] = {"mode": "paper"}
    assert plan.fit_mode(config, "gpal") == "paper" and plan.fit_mode(config, "spiral") == "fast"
    settings = plan.trial_settings(config, "gpal", "parabola")
    assert "mode" not in settings["fit"] and "budget_samples" not in settings
    expected = plan.expected_settings(config, ["gpal", "spiral"])
    assert expected["gpal"]["parabola"]["fit"]["mode"] == "paper"
    assert expected["spiral"]["parabola"]["fit"]["mode"] == "fast"
    budget = plan.surface_budget(config, CATALOG, "townsend")
    paper, fast = plan.trial_runtime(budget, "paper"), plan.trial_runtime(budget, "fast")
    assert paper > 10 * fast and plan.trial_runtime(budget, "paper", attempt=2) == 2 * paper


def test_settings_name_a_budget_and_a_stopping_rule_only_when_the_config_does(
    config: dict,
) -> None:
    plain = plan.trial_settings(config, "gpal", "parabola")
    assert "stop" not in plain and "stopping" not in plain
    config["stopping"]["stop"] = "loo_settle"
    config["surface_budgets"] = {"parabola": 40}
    settings = plan.trial_settings(config, "gpal", "parabola")
    assert settings["stop"] == "loo_settle" and settings["budget_samples"] == 40
    assert "budget_samples" not in plan.trial_settings(config, "gpal", "townsend")


def test_the_default_study_plans_192_trials_and_passes(config: dict) -> None:
    assert plan.trial_count(config) == 192
    plan.check_plan(config, CATALOG)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda c: c["strategies"]["gpal"].update(horizons=["2"]),
         "strategies.gpal.horizons: '2' is not a horizon of gpal: use its declared horizons"),
        (lambda c: c.update(surface_budgets={"parabola": 10}),
         "trial.n0 = 10 is not below the budget of 10 samples on parabola "
         "(surface_budgets.parabola): lower n0 or raise the budget"),
        (lambda c: c.update(surface_budgets={"parabola": 442}),
         "surface_budgets.parabola = 442 exceeds the 441 cells of parabola"),
        (lambda c: [entry.update(seeds=0) for entry in c["strategies"].values()],
         "no trial left"),
        (lambda c: c["strategies"]["gpal"].update(seeds=20_000), "more than 2000"),
    ],
    ids=["horizon", "walk", "budget", "no trial", "too many"],
)  # fmt: skip
def test_a_config_that_cannot_run_is_one_line(config: dict, change, message: str) -> None:
    config = copy.deepcopy(config)
    change(config)
    with pytest.raises(plan.PlanError) as raised:
        plan.check_plan(config, CATALOG)
    assert str(raised.value).startswith(message) or message in str(raised.value)
    assert "\n" not in str(raised.value)


def test_the_default_study_takes_its_fit_mode_from_the_schedule(config: dict) -> None:
    """workflow/config.yaml names no fit mode: every strategy runs in DEFAULT_MODE, and
    the schema allows exactly the schedule's modes."""
    from gpal.config.settings import SettingsError, check, config_schema
    from gpal.gp.schedule import DEFAULT_MODE, MODES

    assert "mode" not in config["trial"]["fit"]
    assert {plan.fit_mode(config, name) for name in config["strategies"]} == {DEFAULT_MODE}
    schema = config_schema(CATALOG)
    assert schema["$defs"]["fit"]["properties"]["mode"]["enum"] == list(MODES)
    config["trial"]["fit"] = {"mode": "slow"}
    with pytest.raises(SettingsError, match=r"trial\.fit\.mode: 'slow' is not one of"):
        check(config, schema)


def test_the_trial_cap_names_itself_why_and_the_fix(config: dict) -> None:
    """A run may plan up to plan.MAX_TRIALS trials (the DAG is still built in seconds,
    `gpal bench dag`); one more is refused with the cap, the reason and the way out."""
    config = copy.deepcopy(config)
    config["surfaces"] = ["parabola"]
    config["strategies"] = {
        "spiral": {"horizons": ["1"], "seeds": plan.MAX_TRIALS},
        "boustrophedon": {"horizons": ["1"], "seeds": 0},
        "gpal": {"horizons": ["1"], "seeds": 0},
    }
    plan.check_plan(config, CATALOG)
    config["strategies"]["gpal"]["seeds"] = 1
    with pytest.raises(plan.PlanError) as raised:
        plan.check_plan(config, CATALOG)
    assert str(raised.value) == (
        f"{plan.MAX_TRIALS + 1} trials in one run is more than {plan.MAX_TRIALS}, beyond which "
        "Snakemake takes minutes to plan the run before its first job "
        "(docs/troubleshooting.md): split the study into several configs, each with its own "
        "results_dir, or use fewer seeds, horizons or surfaces"
    )


def test_the_settling_rule_takes_gpal_s_default_unless_the_config_sets_one(config: dict) -> None:
    from gpal.database.metrics import MIN_SETTLED

    assert "metrics" not in config  # the default study states no value of its own
    assert plan.min_settled(config) == MIN_SETTLED
    assert plan.min_settled({**config, "metrics": {"min_settled": 4}}) == 4


def test_a_float32_fit_needs_paper_mode_and_the_schema_knows_the_precisions(
    config: dict,
) -> None:
    from gpal.config.settings import config_schema
    from gpal.gp.schedule import PRECISIONS

    schema = config_schema()
    assert schema["$defs"]["fit"]["properties"]["precision"]["enum"] == list(PRECISIONS)
    config["strategies"]["gpal"]["fit"] = {"precision": "float32"}  # in the default fast mode
    with pytest.raises(plan.PlanError) as raised:
        plan.check_plan(config, CATALOG)
    assert str(raised.value).startswith("strategies.gpal: fit precision float32 runs in fit mode")
    config["strategies"]["gpal"]["fit"]["mode"] = "paper"
    plan.check_plan(config, CATALOG)
    settings = plan.expected_settings(config, ["gpal"])["gpal"]["parabola"]
    assert settings["fit"] == {"precision": "float32", "mode": "paper"}
