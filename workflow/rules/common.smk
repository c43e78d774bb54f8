"""Configuration validation and the helpers every rule uses (named for what they return)."""

import json
import os
import re
import shlex
import sys
from pathlib import Path

from gpal.config.settings import config_error


def load_config_catalog():
    """The surface catalog (shipped with gpal) with the config's `catalog` merged over it;
    a bad entry is one line, then exit 1."""
    from gpal.data.surfaces import CatalogError, load_catalog

    try:
        return load_catalog(config.get("catalog"))
    except CatalogError as err:
        raise config_error(err) from None


def validate_config(config, surface_names):
    """The config against gpal's schema (surface names from the catalog), then the checks
    that need two fields; a failure is one line (no schema dump), then exit 1."""
    from gpal.config.settings import SettingsError, check, config_schema

    try:
        check(config, config_schema(surface_names))
    except SettingsError as err:
        raise SystemExit(str(err)) from None


def surface_budget(surface):
    """The sample budget of a trial on ``surface`` (gpal.config.plan.surface_budget)."""
    from gpal.config import plan

    return plan.surface_budget(config, CATALOG, surface)


def check_plan(config):
    """The checks that need several fields (gpal.config.plan.check_plan), before the DAG is
    built: one line, then exit 1."""
    from gpal.config import plan

    try:
        plan.check_plan(config, CATALOG)
    except plan.PlanError as err:
        raise config_error(err) from None


def fill_strategy_defaults():
    """Give each strategy entry that names no horizons the ones its strategy declares
    (gpal.config.plan.with_declared_horizons), once every strategy is registered (the
    strategies' files included, and with them every plugin)."""
    from gpal.config import plan
    from gpal.strategies import REGISTRY

    config["strategies"] = plan.with_declared_horizons(config["strategies"], REGISTRY)


def check_config_files():
    """Each config file this run merges names every key once: YAML would keep the last
    of two silently (else one line, then exit 1). Their syntax was checked before they
    were read: the Snakefile's own by the Snakefile, a --configfile by Snakemake."""
    from gpal.config.settings import config_file_problem

    for path in workflow.configfiles:
        problem = config_file_problem(path)
        if problem:
            raise config_error(problem)


check_config_files()
CATALOG = load_config_catalog()
validate_config(config, CATALOG)


def fill_metrics_defaults():
    """Write the settling rule this run uses into config["metrics"] (the config's
    ``min_settled``, else gpal's default: gpal.config.plan.min_settled), where the rules
    and the report's templates, which see only the config, read it."""
    from gpal.config import plan

    config["metrics"] = {**config.get("metrics", {}), "min_settled": plan.min_settled(config)}


fill_metrics_defaults()
# fill_strategy_defaults() and check_plan(config) run in the Snakefile, once the
# strategies' files (and the plugin files they name) are included, for they need every
# strategy's declared horizons.

#: Every rule's outputs (and logs) go under the config's results folder, so that each
#: study config (workflow/config_jump.yaml, workflow/config_followup.yaml) has its own;
#: data/ (raw, derived and gridded surfaces) is shared by all of them.
RESULTS = config["results_dir"]


def in_results(path):
    """``path`` inside the run's results folder (config `results_dir`, default results)."""
    return f"{RESULTS}/{path}"


#: The file format of every figure the workflow writes (config `figures.format`).
FIGURE_FORMAT = config["figures"]["format"]


def figure_path(stem):
    """The figure file ``stem`` (a path inside the results folder, without suffix) in the
    config's figure format: every figure rule's output and every list of figures."""
    return in_results(f"{stem}.{FIGURE_FORMAT}")


TRACE = in_results("traces/surface={surface}/strategy={strategy}/horizon={horizon}/seed={seed}.parquet")
DATABASE = in_results("gpal.duckdb")
SURFACE_FILE = "data/surfaces/{surface}.parquet"
ENV = os.path.join(workflow.basedir, "workflow", "envs", "gpal.yaml")
RAW = "data/raw/{name}"
DERIVED = "data/derived/{name}"


#: How the receipt `gpal build-db --receipt` writes beside a database once it is in place
#: (gpal.database.receipt) is named: the database's name and this. A rule that reads a
#: database takes its receipt as input, and the database's path from it (database_of).
RECEIPT_SUFFIX = ".receipt.json"


def receipt_of(database):
    """The receipt of ``database``."""
    return f"{database}{RECEIPT_SUFFIX}"


DATABASE_RECEIPT = receipt_of(DATABASE)


def database_path(receipt):
    """The database a receipt is of."""
    return receipt.removesuffix(RECEIPT_SUFFIX)


def database_of(receipt_name):
    """A param function: the database of the rule's input (or output) receipt
    ``receipt_name``."""

    def database(wildcards, input, output):
        return database_path(input.get(receipt_name) or output.get(receipt_name))

    return database


def forget_stale_receipt(database, receipt):
    """Remove ``receipt`` if it no longer describes ``database`` (the file was deleted or
    changed since it was built; gpal.database.receipt), so that Snakemake, which sees
    the receipt only, rebuilds the database; a note says why. Only in the main process:
    a job's own Snakemake (on a cluster node) leaves the receipt its job reads alone."""
    from gpal.database.receipt import receipt_problem

    problem = receipt_problem(Path(receipt), Path(database)) if workflow.is_main_process else None
    if problem:
        print(f"{problem}: it is rebuilt", file=sys.stderr)
        Path(receipt).unlink(missing_ok=True)


forget_stale_receipt(DATABASE, DATABASE_RECEIPT)


def folder_of(output_name):
    """A param function: the folder of the rule's output ``output_name`` (for commands
    that take an output folder, e.g. `--tables`, `--out-dir`)."""

    def folder(wildcards, output):
        return os.path.dirname(output[output_name])

    return folder


def raster_path(name):
    """Where the pipeline keeps a raster a catalog entry names: data/raw/ for a raw_files
    entry, data/derived/ for a derived_dems entry."""
    if name in config["raw_files"]:
        return RAW.format(name=name)
    if name in config["derived_dems"]:
        return DERIVED.format(name=name)
    return None


def check_raster_sources():
    """Every derived DEM comes from a raw file, and every raster a configured surface
    names is a raw or derived file of the config (else one line, then exit 1)."""
    for dem, entry in config["derived_dems"].items():
        if entry["source"] not in config["raw_files"]:
            raise config_error(
                f"derived_dems.{dem}.source {entry['source']!r} is not listed under "
                "raw_files: add it there with its sha256 (and url)"
            )
    wanted = set(config["surfaces"]) | set(config.get("validation", {}).get("surfaces", []))
    for surface in sorted(wanted):
        spec = CATALOG[surface]
        for key, name in (("raster", spec.raster_file), ("dem", spec.dem_file)):
            if spec.is_raster and name and raster_path(name) is None:
                raise config_error(
                    f"surface {surface!r} names {key} {name!r}, which is neither under "
                    "raw_files nor under derived_dems: add it to one of them"
                )


check_raster_sources()


def raw_mirror():
    """The mirror folder: GPAL_RAW_MIRROR if set, else config raw_mirror ('' = none)."""
    return os.environ.get("GPAL_RAW_MIRROR") or config.get("raw_mirror", "")


def export_raw_mirror():
    """Hand the mirror folder to `gpal obtain-raw` through GPAL_RAW_MIRROR, not a param.

    Where the files come from must not decide whether they are fetched again: a rule
    param is a rerun trigger, so a moved mirror (or one with bad copies) would rerun
    obtain_raw, which deletes the verified file in data/raw/ first and then every
    lunar trial. The raw file's SHA-256 stays a param: a new checksum is a new file.
    """
    if raw_mirror():
        os.environ.update(GPAL_RAW_MIRROR=str(Path(raw_mirror()).resolve()))


export_raw_mirror()


def surface_rasters(wildcards):
    """The rasters a surface is built from: its mapped field and its DEM, if any."""
    spec = CATALOG[wildcards.surface]
    if not spec.is_raster:
        return {}
    files = {"raster": raster_path(spec.raster_file)}
    if spec.dem_file:
        files["dem"] = raster_path(spec.dem_file)
    return files


def surface_raster_args(wildcards, input):
    """`gpal grid-surface` flags naming the surface's rasters and, for a surface the config
    adds or changes, its catalog entry (none for a shipped benchmark)."""
    args = []
    if CATALOG[wildcards.surface].is_raster:
        args += ["--raster", input.raster] + (["--dem", input.dem] if hasattr(input, "dem") else [])
    if wildcards.surface in config.get("catalog", {}):
        entry = {wildcards.surface: config["catalog"][wildcards.surface]}
        args += ["--catalog-json", json.dumps(entry, sort_keys=True)]
    return " ".join(shlex.quote(str(a)) for a in args)


def dem_source_path(wildcards):
    """The raw file a derived DEM is decoded from."""
    if wildcards.name not in config["derived_dems"]:
        raise ValueError(f"{wildcards.name} is not listed under derived_dems in the config")
    return RAW.format(name=config["derived_dems"][wildcards.name]["source"])


def dem_recipe_args(wildcards):
    """`gpal derive-dem` flags of one derived_dems entry (its decoding and georeferencing)."""
    spec = config["derived_dems"][wildcards.name]
    args = ["--encoding", spec.get("encoding", "band"), "--band", spec.get("band", 1)]
    args += ["--scale", spec.get("scale", 1.0), "--offset", spec.get("offset", 0.0)]
    if spec.get("nodata") is not None:
        args += ["--nodata", spec["nodata"]]
    if spec.get("crs"):
        args += ["--crs", spec["crs"]]
    if spec.get("corner_xy_m"):
        args += ["--corner-xy-m", *spec["corner_xy_m"], "--cell-m", spec["cell_m"]]
    if spec.get("window"):
        window = spec["window"]
        args += ["--window", *(window[key] for key in ("row", "col", "height", "width"))]
    return " ".join(shlex.quote(str(a)) for a in args)


def check_raw_sources():
    """Stop before any job runs, with one line, at the first raw file the jobs need that
    neither the mirror nor its upstream URL can provide (no mirror and no network)."""
    from gpal.data.raw import source_problem

    mirror = Path(raw_mirror()).resolve() if raw_mirror() else None
    needed = sorted(
        job.wildcards.name for job in workflow.dag.needrun_jobs() if job.rule.name == "obtain_raw"
    )
    for name in needed:
        problem = source_problem(name, mirror, config["raw_files"][name].get("url"))
        if problem:
            raise SystemExit(problem)  # Snakemake releases its lock; a WorkflowError adds a traceback


def raw_source_args(wildcards):
    """`gpal obtain-raw` flags for one raw file: its checksum and its URL (the mirror
    comes from GPAL_RAW_MIRROR, see :func:`export_raw_mirror`)."""
    if wildcards.name not in config["raw_files"]:
        raise ValueError(f"{wildcards.name} is not listed under raw_files in the config")
    spec = config["raw_files"][wildcards.name]
    args = ["--sha256", spec["sha256"]]
    if spec.get("url"):
        args += ["--url", spec["url"]]
    return " ".join(shlex.quote(a) for a in args)


def noise_model_arg(wildcards):
    """`--noise-model` of the config's `noise_model` for a surface the catalog gives the
    paper's Gaussian noise (parabola_noisy, townsend_noisy); none for any other."""
    noisy = CATALOG[wildcards.surface].noise_model == "gaussian"
    return f"--noise-model {config['noise_model']}" if noisy else ""


def strategy_trials(strategy):
    """Every (surface, horizon, seed) trace path of one strategy, from the config."""
    entry = config["strategies"].get(strategy, {"horizons": [], "seeds": 0})
    return expand(
        TRACE,
        surface=config["surfaces"],
        strategy=[strategy],
        horizon=entry["horizons"],
        seed=range(entry["seeds"]),
    )


def all_traces():
    """Every trace the config asks for, strategy by strategy (each needs its trial rule)."""
    for strategy in active_strategies():
        if not rules.has(f"trial_{strategy}"):
            raise config_error(
                f"strategy {strategy!r} has no trial rule: add "
                f"workflow/rules/strategies/{strategy}.smk (README 'Adding a strategy') "
                "or remove it from strategies"
            )
    return [path for strategy in active_strategies() for path in strategy_trials(strategy)]


def run_study_record():
    """This run's study (gpal.config.study_record): its trial settings and planned trials."""
    from gpal.config.study_record import study_record

    prefix = in_results("traces/")
    return study_record(config, [path.removeprefix(prefix) for path in all_traces()])


def check_results_folder():
    """Refuse, before any job, a run that would overwrite another study's results."""
    from gpal.config.study_record import folder_problem

    try:
        problem = folder_problem(Path(RESULTS), run_study_record())
    except ValueError as err:
        raise config_error(err) from None
    if problem:
        raise config_error(problem)


def record_study():
    """Record this run's study in its results folder (when the run starts)."""
    from gpal.config.study_record import write_record

    write_record(Path(RESULTS), run_study_record())


def trial_settings_json(strategy, surface):
    """The JSON settings of one strategy's trials on one surface (gpal.config.plan.trial_settings)."""
    from gpal.config import plan

    return json.dumps(plan.trial_settings(config, strategy, surface), sort_keys=True)


def trial_settings(strategy):
    """The `settings` param of a strategy's trial rule: its settings on the trial's surface."""

    def settings_on_surface(wildcards):
        return trial_settings_json(strategy, wildcards.surface)

    return settings_on_surface


def grid_trial_settings(wildcards):
    """The settings of a validation-grid trial, whose strategy is a wildcard."""
    return trial_settings_json(wildcards.strategy, wildcards.surface)


def stopping_settings():
    """The config's `stopping` section as JSON, for `gpal stopping`."""
    return json.dumps(config["stopping"], sort_keys=True)


def expected_settings():
    """JSON: each active strategy -> each surface -> the settings its trials there run with
    (gpal.config.plan.expected_settings), for `gpal build-db --expect-settings`."""
    from gpal.config import plan

    return json.dumps(plan.expected_settings(config, active_strategies()), sort_keys=True)


def trial_fit_mode(strategy):
    """The fit mode of a strategy's trials (gpal.config.plan.fit_mode)."""
    from gpal.config import plan

    return plan.fit_mode(config, strategy)


def surface_cells(surface):
    """The number of cells of a catalog surface: what a trial's cost grows with (its
    budget is a fraction of it)."""
    from gpal.data.surfaces import nominal_cells

    return nominal_cells(CATALOG[surface])


def trial_priority(wildcards):
    """Longest trials first, so that no core idles at the end of a run."""
    return surface_cells(wildcards.surface)


def data_priority(wildcards):
    """Above every trial's priority: raw files, DEMs and surfaces are built before any
    trial runs, so that the longest trials (which need their surface) can start first."""
    return 1 + max(surface_cells(surface) for surface in config["surfaces"])


def trial_runtime(wildcards, attempt):
    """Minutes a trial may take on a cluster (sbatch -t), from its surface's budget and
    its fit mode: a validation trial's `fit` wildcard, else its strategy's
    (gpal.config.plan.trial_runtime)."""
    from gpal.config import plan

    mode = getattr(wildcards, "fit", None) or plan.fit_mode(config, wildcards.strategy)
    return plan.trial_runtime(surface_budget(wildcards.surface), mode, attempt)


def surface_files():
    return expand(SURFACE_FILE, surface=config["surfaces"])


def figure_files():
    """Every figure the report shows."""
    figures = [figure_path("figures/surfaces")]
    figures += expand(figure_path("figures/{surface}_boxplots"), surface=config["surfaces"])
    figures += expand(
        figure_path("figures/{surface}_{strategy}_example"),
        surface=config["surfaces"],
        strategy=active_strategies(),
    )
    return figures


FOLLOWUP_FIGURE = figure_path("figures/{surface}_followup_curves")


def followup_figure_args(wildcards, input):
    """`gpal followup` flags naming each surface's mean-NRMSE figure."""
    pairs = zip(config["surfaces"], input.figures, strict=True)
    return " ".join(f"--figure {shlex.quote(s)} {shlex.quote(str(f))}" for s, f in pairs)


def section_files():
    """The Markdown page of every report section the config lists (`report_sections`:
    `reproduction`, the seed paper's report, rule write_reproduction; `followup`, the
    follow-up study's section, rule write_followup), for `all`."""
    return [in_results(f"{name}.md") for name in config["report_sections"]]


def section_pages():
    """The HTML page of every listed report section, for `snakemake --report`."""
    return [in_results(f"{name}.html") for name in config["report_sections"]]


def active_strategies():
    """Strategies with at least one seed in the config."""
    return [name for name, entry in config["strategies"].items() if entry["seeds"] > 0]


def strategy_plugin(path):
    """The `plugin` param of a trial rule whose strategy is a plugin file (README 'Adding a
    strategy'): ``--plugin PATH``, and ``--step-seconds`` when the config sets
    `plugin_step_seconds`. The file is imported here as well, so that the config check
    knows the strategy and its declared horizons before any job runs, and the limit is
    checked as `gpal trial` checks it (one line, then exit 1)."""
    from gpal.strategies import StrategyError, load_plugin
    from gpal.strategies.plugins import check_step_seconds

    try:
        load_plugin(path)
    except StrategyError as err:
        raise SystemExit(str(err)) from None
    limit = config.get("plugin_step_seconds")
    if limit is not None:
        try:
            check_step_seconds(limit, "plugin_step_seconds")
        except StrategyError as err:
            raise config_error(err) from None
    return f"--plugin {shlex.quote(path)}" + (f" --step-seconds {limit}" if limit is not None else "")


def trace_pattern(strategy):
    """The trace path pattern of one strategy's trials: its wildcard `strategy` takes the
    strategy's name only (so that resources, which see wildcards, know the strategy)."""
    return TRACE.replace("{strategy}", f"{{strategy,{re.escape(strategy)}}}")


def trial_log(strategy):
    """The log path pattern of one strategy's trials (its wildcards: the trace's)."""
    name = f"{{strategy,{re.escape(strategy)}}}"
    return in_results(f"logs/trial_{name}/{{surface}}_h{{horizon}}_s{{seed}}.log")


wildcard_constraints:
    surface="[a-z0-9_]+",
    horizon="[0-9]+|global",
    seed="[0-9]+",


VALIDATION_TRACE = in_results(
    "validation/fit={fit}/surface={surface}/strategy=gpal/horizon={horizon}/seed={seed}.parquet"
)


def validation_traces():
    """Every validation trace: both fit modes x surfaces x horizons x seeds."""
    spec = config["validation"]
    return expand(
        VALIDATION_TRACE,
        fit=["paper", "fast"],
        surface=spec["surfaces"],
        horizon=spec["horizons"],
        seed=range(spec["first_seed"], spec["first_seed"] + spec["seeds"]),
    )


SHADOW = in_results("validation/shadow/surface={surface}/horizon={horizon}/seed={seed}.parquet")
SHADOW_TRACE = in_results(
    "validation/shadow_traces/surface={surface}/strategy=gpal/horizon={horizon}/"
    "seed={seed}.parquet"
)


def shadow_tables():
    """Every shadow-fit table the config asks for (none without validation.shadow)."""
    spec = config["validation"].get("shadow")
    if not spec:
        return []
    return expand(SHADOW, surface=spec["surfaces"], horizon=spec["horizons"], seed=spec["seeds"])


GRID_VALIDATION_TRACE = in_results(
    "validation/grid/fit={fit}/"
    "surface={surface}/strategy={strategy}/horizon={horizon}/seed={seed}.parquet"
)


def grid_validation_traces(wildcards):
    """The default grid's trials on the validation surfaces in fit mode ``wildcards.fit``.

    A strategy whose configured fit mode is that mode reuses the default run's own traces
    (they are the same trials); the others run under <results>/validation/grid/."""
    paths = []
    for strategy in active_strategies():
        entry = config["strategies"][strategy]
        own = trial_fit_mode(strategy) == wildcards.fit
        pattern = TRACE if own else GRID_VALIDATION_TRACE.replace("{fit}", wildcards.fit)
        paths += expand(
            pattern,
            surface=config["validation"]["surfaces"],
            strategy=[strategy],
            horizon=entry["horizons"],
            seed=range(entry["seeds"]),
        )
    return paths


def grid_validation_claims():
    """The reproduction tables of the validation grid in paper and in fast mode (part 3)."""
    return expand(in_results("validation/grid/fit={fit}/reproduction.csv"), fit=["paper", "fast"])


def fit_mode_of(wildcards):
    """The fit mode of a validation trial, from its path."""
    return wildcards.fit


def grid_seconds_record():
    """The `gpal bench grid` record the speed benchmark prints in its section (b): the file
    config `grid_seconds` names, a declared input (none when empty: "not measured")."""
    path = config.get("grid_seconds", "")
    return [path] if path else []


def grid_seconds_arg(wildcards, input):
    """`--grid-seconds FILE` when the speed benchmark has the grid's record as input."""
    return f"--grid-seconds {shlex.quote(input.grid[0])}" if input.grid else ""


def animation_files():
    """Every GIF and its report page: one per surface and active strategy (its best trial)."""
    pattern = in_results("animations/{surface}_{strategy}.{ext}")
    return expand(
        pattern, surface=config["surfaces"], strategy=active_strategies(), ext=["gif", "html"]
    )


#: The figures of the fast-vs-paper benchmark (`gpal bench compare-fit-modes` names them
#: fast_vs_paper_<kind> in the format it is given).
FIT_MODE_FIGURES = {kind: figure_path(f"benchmarks/fast_vs_paper_{kind}") for kind in ("cells", "shadow")}
#: Outputs of the benchmark targets (`fast_vs_paper`, `speed`) that the report shows.
BENCHMARK_REPORT_FILES = (
    in_results("benchmarks/fast_vs_paper.md"),
    *FIT_MODE_FIGURES.values(),
    in_results("benchmarks/speed.md"),
)


def report_extras():
    """Outputs not in `all` that the report of `report_contents` shows: those of the groups
    config `report_extras` lists (`benchmarks`, `animations`), declared as inputs, so a
    missing one is built rather than silently left out."""
    wanted = config.get("report_extras", [])
    extras = list(BENCHMARK_REPORT_FILES) if "benchmarks" in wanted else []
    return extras + (animation_files() if "animations" in wanted else [])


RUN_FACTS = in_results("run_facts.json")


def add_run_facts_for_the_report():
    """Put the facts of the results on disk (fit mode, trial count, commit, date; written
    by `gpal report --facts`) into config["run_facts"], where the landing text of
    `snakemake --report` (workflow/report/workflow.rst) reads them: its template sees only
    the config. Done after the config was validated; no rule reads the key."""
    path = Path(RUN_FACTS)
    if path.is_file():
        try:
            config["run_facts"] = json.loads(path.read_text())
        except ValueError:
            pass  # a damaged facts file: the landing text says the facts are missing


add_run_facts_for_the_report()
