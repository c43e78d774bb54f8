"""The authors' follow-up scripts as a reference implementation (docs/reference.md).

Target `reference` (not part of `all`): each script runs once per (surface, seed),
unchanged and seeded, through `gpal reference-trial`, which keeps what the run left as a
run record; `gpal reference-read` turns a record into one gpal trace per policy the
script runs (cheap, so a reader change reruns no script); then a database of those
traces, and the comparison with gpal's run of the same design.
"""

from functools import partial

from gpal.reference.scripts import LUNAR_INPUTS, SCRIPTS, SURFACE_ARGUMENT

REFERENCE = config["reference"]
REFERENCE_TRACE = in_results(
    "reference/traces/surface={surface}/strategy={strategy}/horizon={horizon}/seed={seed}.parquet"
)
REFERENCE_RECORD = in_results("reference/runs/script={script}/surface={surface}/seed={seed}.npz")
REFERENCE_DATABASE = in_results("reference/gpal.duckdb")
GPAL_SIDE = os.path.join(REFERENCE["gpal_results"], "gpal.duckdb")
STANDIN_DEM = "data/reference/Shoemaker_5mDEM_standin.tif"
LUNAR_TWIN = "lunar_6km_uniform"


def reference_trace(policy):
    """A policy's trace pattern, with surface and seed left as wildcards."""
    return REFERENCE_TRACE.replace("{strategy}", policy.strategy).replace(
        "{horizon}", policy.horizon
    )


def reference_traces():
    return [
        reference_trace(policy).format(surface=surface, seed=seed)
        for spec in SCRIPTS.values()
        for policy in spec.policies
        for surface in REFERENCE["surfaces"]
        for seed in range(REFERENCE["seeds"])
    ]


def reference_inputs(wildcards):
    """The verified script, gpal's surface, and on the lunar surface its rasters."""
    inputs = {
        "script": RAW.format(name=SCRIPTS[wildcards.script].file),
        "surface": SURFACE_FILE.format(surface=wildcards.surface),
    }
    if SURFACE_ARGUMENT[wildcards.surface] == "Lunar":
        entry = CATALOG[LUNAR_TWIN]
        inputs |= {
            "lamp": raster_path(entry.raster_file),
            "ice": RAW.format(name="Shoemaker_280mIceExposures.tif"),
            "dem": STANDIN_DEM,
        }
    return inputs


def reference_flags(wildcards, input):
    flags = [f"--input {role}={input[role]}" for role in LUNAR_INPUTS.values() if role in input.keys()]
    flags += [f"--stall-seconds {REFERENCE['stall_seconds']}", f"--base-seed {config['trial']['base_seed']}"]
    if REFERENCE["plotting"]:
        flags.append("--plotting")
    if REFERENCE.get("max_iterations"):
        flags.append(f"--max-iterations {REFERENCE['max_iterations']}")
    return " ".join(flags)


def reference_trace_flags(spec, wildcards, output):
    return " ".join(f"--trace {p.suffix}={output[p.suffix]}" for p in spec.policies)


def reference_priority(wildcards):
    """Seed by seed, so that an interrupted run has every script at its first seeds (a
    run's read job outranks every run: its traces are there as soon as it can be)."""
    return 1000 - int(wildcards.seed)


rule reference_dem:
    input:
        lamp=raster_path(CATALOG[LUNAR_TWIN].raster_file),
        dem=raster_path(CATALOG[LUNAR_TWIN].dem_file),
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
        crs=CATALOG[LUNAR_TWIN].raster_crs,
    shell:
        "gpal reference-dem --lamp {input.lamp} --dem {input.dem} --crs {params.crs:q}"
        " --out {output.dem} 2> {log}"


rule reference_run:
    input:
        unpack(reference_inputs),
    output:
        record=REFERENCE_RECORD,
    conda:
        ENV
    log:
        in_results("logs/reference/script={script}/surface={surface}/seed={seed}.log"),
    threads: 1
    priority: reference_priority
    resources:
        mem_mb=lambda wildcards: 6000 if SURFACE_ARGUMENT[wildcards.surface] == "Lunar" else 1500,
        runtime=60,
    wildcard_constraints:
        script="|".join(SCRIPTS),
        surface="|".join(SURFACE_ARGUMENT),
        seed=r"\d+",
    params:
        flags=reference_flags,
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
            **{p.suffix: reference_trace(p) for p in _spec.policies},
        conda:
            ENV
        log:
            in_results(f"logs/reference_read/script={_name}/surface={{surface}}/seed={{seed}}.log"),
        threads: 1
        priority: lambda wildcards: reference_priority(wildcards) + 1000
        resources:
            mem_mb=1000,
            runtime=5,
        wildcard_constraints:
            surface="|".join(SURFACE_ARGUMENT),
            seed=r"\d+",
        params:
            traces=partial(reference_trace_flags, _spec),
        shell:
            "gpal reference-read --record {input.record} --surface-file {input.surface}"
            " {params.traces} 2> {log}"


rule reference_database:
    input:
        traces=reference_traces(),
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


rule reference_gpal_side:
    """gpal's run of the same design, when it is missing: its own Snakemake run with its
    config files (results in gpal_results), given every core this run has."""
    output:
        database=GPAL_SIDE,
    log:
        in_results("logs/reference_gpal_side.log"),
    threads: workflow.cores
    resources:
        mem_mb=6000,
        runtime=600,
    params:
        configs=" ".join(REFERENCE["gpal_configs"]),
        results=REFERENCE["gpal_results"],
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
