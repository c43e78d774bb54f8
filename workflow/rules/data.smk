"""Raw inputs (mirror or upstream URL, SHA-256 checked) and the gridded surfaces."""


rule obtain_raw:
    output:
        raw="data/raw/{name}",
    conda:
        ENV
    log:
        "results/logs/obtain_raw/{name}.log",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=30,
    params:
        source=raw_source_args,
    wildcard_constraints:
        name="[^/]+\\.tif",
    shell:
        "gpal obtain-raw --name {wildcards.name} {params.source} --out {output.raw} 2> {log}"


rule grid_surface:
    input:
        raw=raw_file_paths,
    output:
        surface=SURFACE_FILE,
    conda:
        ENV
    log:
        "results/logs/grid_surface/{surface}.log",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
    params:
        noise=noise_model_arg,
    shell:
        "gpal grid-surface --surface {wildcards.surface} --raw-dir data/raw {params.noise}"
        " --out {output.surface} 2> {log}"
