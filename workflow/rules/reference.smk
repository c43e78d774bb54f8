"""The authors' scripts as a reference implementation (docs/reference.md).

Target `reference` (not part of `all`): each script runs once per (surface, seed) of
its study, seeded, unchanged (the seed paper's with its BNN half cut by a patch),
through `gpal reference-trial`, which keeps what the run left as a run record;
`gpal reference-read` turns a record into one gpal trace per policy the script runs
(cheap, so a reader change reruns no script); then per study a database of those traces
and the comparison with gpal's run of the same design.
"""

from gpal.reference import plan
from gpal.reference.scripts import PATCHES, SCRIPTS, surface_names

REFERENCE = config["reference"]
REFERENCE_STUDIES = plan.studies(REFERENCE)
REFERENCE_TRACE = in_results(
    "reference/traces/surface={surface}/strategy={strategy}/horizon={horizon}/seed={seed}.parquet"
)
REFERENCE_RECORD = in_results("reference/runs/script={script}/surface={surface}/seed={seed}.npz")
REFERENCE_RUNS = plan.planned_runs(REFERENCE)
#: Per study, the database of the scripts' traces and gpal's side of the comparison.
REFERENCE_DATABASE = {
    "followup": in_results("reference/gpal.duckdb"),
    "paper": in_results("reference/paper.duckdb"),
}
GPAL_SIDE = {
    study: os.path.join(settings["gpal_results"], "gpal.duckdb")
    for study, settings in REFERENCE_STUDIES.items()
}
#: The seed paper's claims only the scripts reproduce are re-checked on gpal's run with
#: the scripts' choices (gpal.reference.choices), where the study names one.
CHOICES = (REFERENCE_STUDIES.get("paper") or {}).get("choices")
CHOICES_DATABASE = os.path.join(CHOICES["results"], "gpal.duckdb") if CHOICES else None
#: gpal's own runs the comparison reads, each under its config files: name -> (configs,
#: database).
GPAL_RUNS = {
    f"gpal_side_{study}": (settings["gpal_configs"], GPAL_SIDE[study])
    for study, settings in REFERENCE_STUDIES.items()
}
if CHOICES:
    GPAL_RUNS["choices"] = (CHOICES["configs"], CHOICES_DATABASE)
#: Under a run's own config (the nested run itself), build_database makes its database.
GPAL_RUNS = {name: run for name, run in GPAL_RUNS.items() if run[1] != DATABASE}
for _configs, _database in GPAL_RUNS.values():
    forget_stale_receipt(_database, receipt_of(_database))  # a deleted one is re-made
STANDIN_DEM = "data/reference/Shoemaker_5mDEM_standin.tif"
LUNAR_TWIN = CATALOG["lunar_6km_uniform"]


rule reference_dem:
    input:
        lamp=raster_path(LUNAR_TWIN.raster_file),
        dem=raster_path(LUNAR_TWIN.dem_file),
    output:
        dem=STANDIN_DEM,
    conda:
        ENV
    log:
        in_results("logs/reference_dem.log"),
    threads: 1
    priority: data_priority
    resources:
        mem_mb=2000,
        runtime=15,
    params:
        crs=LUNAR_TWIN.raster_crs,
    shell:
        "gpal reference-dem --lamp {input.lamp} --dem {input.dem} --crs {params.crs:q}"
        " --out {output.dem} 2> {log}"


rule reference_run:
    input:
        script=lambda w: RAW.format(name=SCRIPTS[w.script].file),
        surface=SURFACE_FILE,
        lunar=lambda w: (
            [raster_path(LUNAR_TWIN.raster_file), RAW.format(name=plan.ICE_RASTER), STANDIN_DEM]
            if plan.is_lunar(w.surface)
            else []
        ),
        patches=lambda w: [str(PATCHES / name) for name in SCRIPTS[w.script].patches(w.surface)],
    output:
        record=REFERENCE_RECORD,
    conda:
        ENV
    log:
        in_results("logs/reference/script={script}/surface={surface}/seed={seed}.log"),
    threads: 1
    priority: lambda w: plan.priority(w.seed)
    resources:
        mem_mb=lambda w: 6000 if plan.is_lunar(w.surface) else 1500,
        runtime=60,
    wildcard_constraints:
        script="|".join(SCRIPTS),
        surface="|".join(surface_names()),
        seed=r"\d+",
    params:
        flags=lambda w, input: plan.run_flags(
            REFERENCE,
            config["trial"]["base_seed"],
            dict(zip(["lamp", "ice", "dem"], input.lunar)),
        ),
    shell:
        "OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 gpal reference-trial --script {wildcards.script}"
        " --script-file {input.script} --surface-file {input.surface} --seed {wildcards.seed}"
        " {params.flags} --record {output.record} 2> {log}"


for _name, _spec in SCRIPTS.items():

    rule:
        name:
            f"reference_read_{_name}"
        input:
            record=REFERENCE_RECORD.replace("{script}", _name),
            surface=SURFACE_FILE,
        output:
            **{plan.output_key(p): plan.policy_pattern(REFERENCE_TRACE, p) for p in _spec.policies},
        conda:
            ENV
        log:
            in_results(f"logs/reference_read/script={_name}/surface={{surface}}/seed={{seed}}.log"),
        threads: 1
        priority: lambda w: plan.priority(w.seed) + 1000  # a read outranks every run
        resources:
            mem_mb=1000,
            runtime=5,
        wildcard_constraints:
            surface="|".join(_spec.surfaces),
            seed=r"\d+",
        params:
            traces=lambda w, output, script=_name: plan.trace_flags(script, output),
        shell:
            "gpal reference-read --record {input.record} --surface-file {input.surface}"
            " {params.traces} 2> {log}"


for _study, _settings in REFERENCE_STUDIES.items():

    rule:
        name:
            f"reference_database_{_study}"
        input:
            traces=plan.planned_traces(REFERENCE_TRACE, REFERENCE, _study),
            surfaces=expand(SURFACE_FILE, surface=_settings["surfaces"]),
        output:
            database=REFERENCE_DATABASE[_study],
        conda:
            ENV
        log:
            in_results(f"logs/reference_database_{_study}.log"),
        threads: 1
        resources:
            mem_mb=3000,
            runtime=30,
        shell:
            "gpal build-db --traces {input.traces} --surfaces {input.surfaces}"
            " --out {output.database} 2> {log}"


for _name, (_configs, _database) in GPAL_RUNS.items():

    rule:
        """A gpal run the comparison reads, when it is missing: its own Snakemake run with
        its config files (results beside its database), given every core this run has."""
        name:
            f"reference_{_name}"
        output:
            receipt=receipt_of(_database),
        conda:
            ENV
        log:
            in_results(f"logs/reference_{_name}.log"),
        threads: lambda wildcards: workflow.cores  # every core (read only when it runs)
        resources:
            mem_mb=6000,
            runtime=600,
        params:
            configs=" ".join(_configs),
            results=lambda w, output: os.path.dirname(output.receipt),
        shell:
            "snakemake --nolock --cores {threads} --configfile {params.configs}"
            " --config results_dir={params.results} -- {output.receipt} > {log} 2>&1"


if "followup" in REFERENCE_STUDIES:

    rule reference_followup:
        input:
            gpal=receipt_of(GPAL_SIDE["followup"]),
            authors=REFERENCE_DATABASE["followup"],
        output:
            report=in_results("reference/followup.md"),
            html=report(
                in_results("reference/followup.html"),
                category="Reference implementation",
                caption="../report/followup.rst",
            ),
            table=in_results("reference/followup.csv"),
            headline=in_results("reference/followup_headline.txt"),
        conda:
            ENV
        log:
            in_results("logs/reference_followup.log"),
        threads: 1
        resources:
            mem_mb=1500,
            runtime=10,
        params:
            gpal=database_of("gpal"),
        shell:
            "gpal followup --database {params.gpal} --reference-database {input.authors}"
            " --out {output.report} --csv {output.table} --headline {output.headline}"
            " --html {output.html} 2> {log}"


if "paper" in REFERENCE_STUDIES:

    rule reference_reproduction:
        input:
            gpal=receipt_of(GPAL_SIDE["paper"]),
            authors=REFERENCE_DATABASE["paper"],
            choices=[receipt_of(CHOICES_DATABASE)] if CHOICES else [],
        output:
            report=in_results("reference/reproduction.md"),
            html=report(
                in_results("reference/reproduction.html"),
                category="Reference implementation",
                caption="../report/reference_reproduction.rst",
            ),
            table=in_results("reference/reproduction.csv"),
            headline=in_results("reference/reproduction_headline.txt"),
        conda:
            ENV
        log:
            in_results("logs/reference_reproduction.log"),
        threads: 1
        resources:
            mem_mb=1500,
            runtime=10,
        params:
            gpal=database_of("gpal"),
            choices=lambda w, input: (
                f"--choices-database {database_path(input.choices[0])}" if input.choices else ""
            ),
        shell:
            "gpal report --database {params.gpal} --reference-database {input.authors}"
            " {params.choices} --no-figures --out {output.report} --csv {output.table}"
            " --headline {output.headline} --html {output.html} 2> {log}"


rule reference_combined:
    """Every study's trials of both implementations in one database (column
    implementation): gpal's side and the authors' scripts' of each study run."""
    input:
        gpal=[receipt_of(GPAL_SIDE[study]) for study in REFERENCE_STUDIES],
        authors=[REFERENCE_DATABASE[study] for study in REFERENCE_STUDIES],
    output:
        database=in_results("reference/combined.duckdb"),
    conda:
        ENV
    log:
        in_results("logs/reference_combined.log"),
    threads: 1
    resources:
        mem_mb=3000,
        runtime=15,
    params:
        databases=lambda w, input: " ".join(
            f"--database {d}" for d in [*map(database_path, input.gpal), *input.authors]
        ),
    shell:
        "gpal combine-db {params.databases} --out {output.database} 2> {log}"


rule reference:
    """Per study run, its database and its report, and the combined database."""
    default_target: False
    input:
        rules.reference_combined.output,
        rules.reference_followup.output if "followup" in REFERENCE_STUDIES else [],
        rules.reference_reproduction.output if "paper" in REFERENCE_STUDIES else [],
