"""The authors' follow-up scripts as a reference implementation (docs/reference.md).

Target `reference` (not part of `all`): each script runs once per (surface, seed),
unchanged and seeded, through `gpal reference-trial`, which keeps what the run left as a
run record; `gpal reference-read` turns a record into one gpal trace per policy the
script runs (cheap, so a reader change reruns no script); then a database of those
traces, and the comparison with gpal's run of the same design.
"""

from gpal.reference import plan
from gpal.reference.scripts import SCRIPTS, SURFACE_ARGUMENT

REFERENCE = config["reference"]
REFERENCE_TRACE = in_results(
    "reference/traces/surface={surface}/strategy={strategy}/horizon={horizon}/seed={seed}.parquet"
)
REFERENCE_RECORD = in_results("reference/runs/script={script}/surface={surface}/seed={seed}.npz")
REFERENCE_DATABASE = in_results("reference/gpal.duckdb")
GPAL_SIDE = os.path.join(REFERENCE["gpal_results"], "gpal.duckdb")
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
        surface="|".join(SURFACE_ARGUMENT),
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
            **{p.suffix: plan.policy_pattern(REFERENCE_TRACE, p) for p in _spec.policies},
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
            surface="|".join(SURFACE_ARGUMENT),
            seed=r"\d+",
        params:
            traces=lambda w, output, script=_name: plan.trace_flags(script, output),
        shell:
            "gpal reference-read --record {input.record} --surface-file {input.surface}"
            " {params.traces} 2> {log}"


rule reference_database:
    input:
        traces=plan.planned_traces(REFERENCE_TRACE, REFERENCE),
        surfaces=expand(SURFACE_FILE, surface=REFERENCE["surfaces"]),
    output:
        database=REFERENCE_DATABASE,
    conda:
        ENV
    log:
        in_results("logs/reference_database.log"),
    threads: 1
    resources:
        mem_mb=3000,
        runtime=30,
    shell:
        "gpal build-db --traces {input.traces} --surfaces {input.surfaces}"
        " --out {output.database} 2> {log}"


if GPAL_SIDE != DATABASE:  # under the follow-up's own config, rule build_database makes it

    rule reference_gpal_side:
        """gpal's run of the same design, when it is missing: its own Snakemake run with its
        config files (results in gpal_results), given every core this run has."""
        output:
            database=GPAL_SIDE,
        conda:
            ENV
        log:
            in_results("logs/reference_gpal_side.log"),
        threads: lambda wildcards: workflow.cores  # every core (read only when it runs)
        resources:
            mem_mb=6000,
            runtime=600,
        params:
            configs=" ".join(REFERENCE["gpal_configs"]),
            results=lambda w, output: os.path.dirname(output.database),
        shell:
            "snakemake --nolock --cores {threads} --configfile {params.configs}"
            " --config results_dir={params.results} -- {output.database} > {log} 2>&1"


rule reference_followup:
    input:
        gpal=GPAL_SIDE,
        authors=REFERENCE_DATABASE,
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
    shell:
        "gpal followup --database {input.gpal} --reference-database {input.authors}"
        " --out {output.report} --csv {output.table} --headline {output.headline}"
        " --html {output.html} 2> {log}"


rule reference:
    default_target: False
    input:
        rules.reference_database.output,
        rules.reference_followup.output,
