"""gpal: raw LAMP + DEM -> gridded surfaces -> one trace per trial -> DuckDB -> figures.

Run `snakemake -j2`; see README.md. Rules live in workflow/rules/, one file per
strategy under workflow/rules/strategies/.
"""

from snakemake.utils import min_version

from gpal.config.settings import config_error, config_file_problem

min_version("8.0")

# Snakemake's own message for a config file it cannot parse names neither file nor line.
WORKFLOW_CONFIG = "workflow/config.yaml"
if config_file_problem(WORKFLOW_CONFIG):
    raise config_error(config_file_problem(WORKFLOW_CONFIG))


configfile: WORKFLOW_CONFIG


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/data.smk"
include: "workflow/rules/trial.smk"


for strategy_rules in sorted(Path(workflow.basedir, "workflow/rules/strategies").glob("*.smk")):

    include: strategy_rules


fill_strategy_defaults()
check_plan(config)
check_results_folder()


onstart:
    check_raw_sources()
    record_study()


include: "workflow/rules/aggregate.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/animations.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/followup.smk"
include: "workflow/rules/benchmarks.smk"
include: "workflow/rules/stopping.smk"
include: "workflow/rules/reference.smk"


rule all:
    default_target: True
    input:
        # The traces are listed here too: a trace deleted after the database was built
        # (as check_traces tells the user to) is then re-made, and the database with it.
        traces=all_traces(),
        database=DATABASE_RECEIPT,
        figures=figure_files(),
        sections=section_files(),
