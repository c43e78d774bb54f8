"""The study a config plans, as pure functions of the config and the surface catalog:
each surface's sample budget, each strategy's fit, the settings every trial runs with,
its cluster run time, and the checks that need several fields at once.

The workflow (``workflow/rules/common.smk``) keeps the paths and the functions Snakemake
calls; what a trial is and whether a config can run is decided here, once, where unit
tests reach it. A config that cannot run raises :class:`PlanError` with one line naming
the field and the fix.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

from gpal.config.settings import sample_budget, walk_problem
from gpal.data.surfaces import SurfaceSpec, nominal_cells
from gpal.database.metrics import MIN_SETTLED
from gpal.gp.schedule import DEFAULT_MODE, DEFAULT_PRECISION, precision_problem

if TYPE_CHECKING:
    from gpal.strategies.base import StrategyInfo

Config = Mapping[str, Any]
Catalog = Mapping[str, SurfaceSpec]

#: The most trials one run may plan: Snakemake builds the DAG of every job before the
#: first starts, in seconds up to this size and in minutes beyond it (measured by
#: `gpal bench dag`, docs/troubleshooting.md "How many trials one run holds").
MAX_TRIALS = 2_000


class PlanError(ValueError):
    """A config whose plan cannot run: one line naming the field and the fix."""


def surface_budget(config: Config, catalog: Catalog, surface: str) -> int:
    """The sample budget of a trial on ``surface``: its ``surface_budgets`` entry, else
    ceil(budget_fraction x cells), cells counted from the catalog entry alone."""
    samples = config.get("surface_budgets", {}).get(surface)
    fraction = config["trial"]["budget_fraction"]
    return sample_budget(fraction, samples, nominal_cells(catalog[surface]))


def min_settled(config: Config) -> int:
    """How many models a converged trial's RMSE must stay settled for: the config's
    ``metrics.min_settled``, else :data:`gpal.database.metrics.MIN_SETTLED`."""
    return int(config.get("metrics", {}).get("min_settled", MIN_SETTLED))


def budget_source(config: Config, surface: str) -> str:
    """Where a surface's budget comes from, for messages."""
    if surface in config.get("surface_budgets", {}):
        return f"surface_budgets.{surface}"
    return f"budget_fraction {config['trial']['budget_fraction']}"


def strategy_fit(config: Config, strategy: str) -> dict[str, Any]:
    """The fit settings of a strategy's trials: the trial's ``fit``, then the strategy's
    own ``fit`` over it."""
    return {**config["trial"]["fit"], **config["strategies"].get(strategy, {}).get("fit", {})}


def with_declared_horizons(
    strategies: Mapping[str, Mapping[str, Any]], registry: Mapping[str, StrategyInfo]
) -> dict[str, dict[str, Any]]:
    """The config's ``strategies``, each entry that names no ``horizons`` given the ones
    its strategy declares in ``registry`` (``@register(horizons=...)``), so that a config
    need not copy them; a strategy not registered is left as it is (the workflow names
    its missing rule file)."""
    return {
        name: {"horizons": list(registry[name].horizons), **entry}
        if "horizons" not in entry and name in registry
        else dict(entry)
        for name, entry in strategies.items()
    }


def fit_mode(config: Config, strategy: str) -> str:
    """The fit mode a strategy's trials run in (the schedule's default if none is set)."""
    return strategy_fit(config, strategy).get("mode", DEFAULT_MODE)


def trial_settings(config: Config, strategy: str, surface: str) -> dict[str, Any]:
    """The settings one strategy's trials on one surface run with (``gpal trial
    --settings-json``; the fit mode goes by ``--fit``): the trial settings, the strategy's
    fit, the surface's budget if ``surface_budgets`` sets one, and the stopping rule with
    the rules' parameters if ``stopping.stop`` names one (each only then, so that a config
    without them passes the settings it always did and its trials are not rerun)."""
    settings = dict(config["trial"])
    fit = strategy_fit(config, strategy)
    settings["fit"] = {key: value for key, value in fit.items() if key != "mode"}
    if surface in config.get("surface_budgets", {}):
        settings["budget_samples"] = config["surface_budgets"][surface]
    stopping = config["stopping"]
    if stopping["stop"] is not None:
        settings |= {"stop": stopping["stop"], "stopping": stopping["rules"]}
    return settings


def expected_settings(
    config: Config, strategies: Iterable[str]
) -> dict[str, dict[str, dict[str, Any]]]:
    """Each strategy -> each surface -> the settings its trials there run with, fit mode
    included (``gpal build-db --expect-settings``: a trace run otherwise is refused)."""
    expected: dict[str, dict[str, dict[str, Any]]] = {}
    for strategy in strategies:
        expected[strategy] = {}
        for surface in config["surfaces"]:
            settings = trial_settings(config, strategy, surface)
            settings["fit"] = settings["fit"] | {"mode": fit_mode(config, strategy)}
            expected[strategy][surface] = settings
    return expected


def trial_runtime(budget: int, mode: str, attempt: int = 1) -> int:
    """Minutes a trial of ``budget`` samples in fit ``mode`` may take on a cluster
    (sbatch -t). Paper mode refits at every sample at a cost of order n^3 each, so its
    limit grows with the cube of the budget: 3 minutes per (221 samples)^3, a margin over
    a paper-mode parabola trial of 221 samples on one core (``snakemake -j1 speed``
    measures one); fast mode gets a flat limit. A retry doubles it."""
    minutes = 3 * (budget / 221) ** 3 if mode == "paper" else 5
    return int(max(10, round(minutes))) * attempt


def horizon_problem(
    where: str, strategy: str, horizons: Iterable[str], declared: Iterable[str]
) -> str | None:
    """A horizon the config lists for ``strategy`` that it does not declare (None: none)."""
    allowed = list(declared)
    for horizon in horizons:
        if horizon not in allowed:
            return (
                f"{where}: {horizon!r} is not a horizon of {strategy}: use its declared "
                f"horizons {', '.join(allowed)}"
            )
    return None


def trial_count(config: Config) -> int:
    """The number of trials the config plans."""
    return sum(
        len(entry.get("horizons", ())) * entry["seeds"] * len(config["surfaces"])
        for entry in config["strategies"].values()
    )


def check_plan(config: Config, catalog: Catalog) -> None:
    """The checks that need several fields, made before the DAG is built: a budget above
    its surface's cells, a horizon the strategy does not declare, an initial walk as long
    as the budget, a fit precision its fit mode cannot run, a stopping rule its parameters
    cannot build, no trial at all, or more trials than a run can hold (:class:`PlanError`,
    one line)."""
    from gpal.stopping import RULES, StoppingError, make_rule
    from gpal.strategies import REGISTRY

    for surface, samples in config.get("surface_budgets", {}).items():
        cells = nominal_cells(catalog[surface])
        if samples > cells:
            raise PlanError(
                f"surface_budgets.{surface} = {samples} exceeds the {cells} cells of "
                f"{surface} (a cell is never sampled twice): lower it"
            )
    n0 = config["trial"]["n0"]
    for name, entry in config["strategies"].items():
        info = REGISTRY.get(name)  # unknown: the workflow names the missing rule file
        if info is None or entry["seeds"] == 0:
            continue
        fit = strategy_fit(config, name)
        problem = precision_problem(fit_mode(config, name), fit.get("precision", DEFAULT_PRECISION))
        if problem:
            raise PlanError(f"strategies.{name}: {problem}")
        where = f"strategies.{name}.horizons"
        problem = horizon_problem(where, name, entry["horizons"], info.horizons)
        if problem:
            raise PlanError(problem)
        if not getattr(info.factory, "science_driven", False):
            continue
        for surface in config["surfaces"]:
            budget = surface_budget(config, catalog, surface)
            problem = walk_problem(n0, budget)
            if problem:
                raise PlanError(
                    f"trial.{problem} on {surface} ({budget_source(config, surface)}): "
                    "lower n0 or raise the budget"
                )
    if "validation" in config:
        spec = config["validation"]
        gpal_horizons = REGISTRY["gpal"].horizons
        for where, horizons in (
            ("validation.horizons", spec["horizons"]),
            ("validation.shadow.horizons", (spec.get("shadow") or {}).get("horizons", [])),
        ):
            problem = horizon_problem(where, "gpal", horizons, gpal_horizons)
            if problem:
                raise PlanError(problem)
    stop, rules = config["stopping"]["stop"], config["stopping"]["rules"]
    try:
        for name in RULES if stop is None else [stop]:  # a bad combination, before the DAG
            make_rule(name, rules)
    except StoppingError as err:
        raise PlanError(f"stopping: {err}") from None
    trials = trial_count(config)
    if trials == 0:
        raise PlanError(
            "no trial left (every strategy has seeds: 0 or no surface is listed): "
            "give a strategy seeds >= 1"
        )
    if trials > MAX_TRIALS:
        raise PlanError(
            f"{trials} trials in one run is more than {MAX_TRIALS}, beyond which Snakemake "
            "takes minutes to plan the run before its first job (docs/troubleshooting.md): "
            "split the study into several configs, each with its own results_dir, or use "
            "fewer seeds, horizons or surfaces"
        )
