"""Raw inputs (mirror or upstream URL, SHA-256 checked), derived DEMs, gridded surfaces."""


rule obtain_raw:
    output:
        raw=RAW,
    conda:
        ENV
    log:
        in_results("logs/obtain_raw/{name}.log"),
    threads: 1
    priority: data_priority
    resources:
        mem_mb=1000,
        runtime=30,
    params:
        source=raw_source_args,
    wildcard_constraints:
        name="[^/]+",
    shell:
        "gpal obtain-raw --name {wildcards.name} {params.source} --out {output.raw} 2> {log}"


rule derive_dem:
    input:
        source=dem_source_path,
    output:
        dem=DERIVED,
    conda:
        ENV
    log:
        in_results("logs/derive_dem/{name}.log"),
    threads: 1
    priority: data_priority
    resources:
        mem_mb=2000,
        runtime=15,
    params:
        recipe=dem_recipe_args,
    wildcard_constraints:
        name="[^/]+",
    shell:
        "gpal derive-dem --source {input.source} {params.recipe} --out {output.dem} 2> {log}"


rule grid_surface:
    input:
        unpack(surface_rasters),
    output:
        surface=SURFACE_FILE,
    conda:
        ENV
    log:
        in_results("logs/grid_surface/{surface}.log"),
    threads: 1
    priority: data_priority
    resources:
        mem_mb=2000,
        runtime=15,
    params:
        rasters=surface_raster_args,
        noise=noise_model_arg,
    shell:
        "gpal grid-surface --surface {wildcards.surface} {params.rasters} {params.noise}"
        " --out {output.surface} 2> {log}"
