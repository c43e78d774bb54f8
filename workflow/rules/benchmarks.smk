"""Benchmarks: fast fit mode validated against paper mode, and the speed figures.

Targets: `snakemake -j2 fast_vs_paper` and `snakemake -j2 speed` (not part of `all`).
"""

use rule trial_template as trial_gpal_validation with:
    output:
        trace=VALIDATION_TRACE,
    log:
        in_results("logs/trial_gpal_validation/{fit}_{surface}_h{horizon}_s{seed}.log"),
    params:
        strategy="gpal",
        settings=trial_settings("gpal"),
        fit=fit_mode_of,
        plugin="",
    wildcard_constraints:
        fit="paper|fast",


rule shadow_fit:
    input:
        surface=SURFACE_FILE,
    output:
        shadow=SHADOW,
        trace=SHADOW_TRACE,
    conda:
        ENV
    log:
        in_results("logs/shadow_fit/{surface}_h{horizon}_s{seed}.log"),
    params:
        settings=trial_settings("gpal"),
        every=config["validation"].get("shadow", {}).get("every", 50),
    threads: 1
    resources:
        mem_mb=1500,
        runtime=90,
    shell:
        "OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 gpal trial"
        " --surface {wildcards.surface} --surface-file {input.surface}"
        " --strategy gpal --horizon {wildcards.horizon} --seed {wildcards.seed} --fit fast"
        " --settings-json {params.settings:q} --shadow-every {params.every}"
        " --shadow-out {output.shadow} --out {output.trace} 2> {log}"


use rule trial_template as trial_grid_validation with:
    output:
        trace=GRID_VALIDATION_TRACE,
    log:
        in_results("logs/trial_grid_validation/{fit}_{surface}_{strategy}_h{horizon}_s{seed}.log"),
    params:
        strategy=lambda wildcards: wildcards.strategy,
        settings=grid_trial_settings,
        fit=fit_mode_of,
        plugin="",
    wildcard_constraints:
        fit="paper|fast",
        strategy="[a-z0-9_]+",


rule grid_validation_report:
    input:
        traces=grid_validation_traces,
        surfaces=expand(SURFACE_FILE, surface=config["validation"]["surfaces"]),
    output:
        database=in_results("validation/grid/fit={fit}/gpal.duckdb"),
        report=in_results("validation/grid/fit={fit}/reproduction.md"),
        table=in_results("validation/grid/fit={fit}/reproduction.csv"),
        headline=in_results("validation/grid/fit={fit}/reproduction_headline.txt"),
    conda:
        ENV
    log:
        in_results("logs/grid_validation_report/{fit}.log"),
    params:
        min_settled=config["metrics"]["min_settled"],
    wildcard_constraints:
        fit="paper|fast",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=20,
    shell:
        "(gpal build-db --traces {input.traces} --surfaces {input.surfaces}"
        " --min-settled {params.min_settled} --out {output.database}"
        " && gpal report --database {output.database} --out {output.report}"
        " --csv {output.table} --headline {output.headline}) 2> {log}"


rule compare_fit_modes:
    input:
        traces=validation_traces(),
        surfaces=expand(SURFACE_FILE, surface=config["validation"]["surfaces"]),
        shadow=shadow_tables(),
        claims=grid_validation_claims(),
    output:
        table=report(
            in_results("benchmarks/fast_vs_paper.md"),
            category="Benchmarks",
            caption="../report/fast_vs_paper.rst",
        ),
        csv=in_results("benchmarks/fast_vs_paper.csv"),
        claims=in_results("benchmarks/fast_vs_paper_claims.csv"),
        headline=in_results("benchmarks/fast_vs_paper_headline.txt"),
        shadow=in_results("benchmarks/fast_vs_paper_shadow.csv"),
        cells_figure=report(
            FIT_MODE_FIGURES["cells"],
            category="Benchmarks",
            caption="../report/fast_vs_paper.rst",
        ),
        shadow_figure=report(
            FIT_MODE_FIGURES["shadow"],
            category="Benchmarks",
            caption="../report/fast_vs_paper.rst",
        ),
    conda:
        ENV
    log:
        in_results("logs/compare_fit_modes.log"),
    params:
        min_settled=config["metrics"]["min_settled"],
        out_dir=folder_of("csv"),
        figure_format=FIGURE_FORMAT,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    shell:
        "gpal bench compare-fit-modes --traces {input.traces} --surfaces {input.surfaces}"
        " --shadow {input.shadow} --claims {input.claims}"
        " --min-settled {params.min_settled} --out-dir {params.out_dir}"
        " --figure-format {params.figure_format} 2> {log}"


rule fast_vs_paper:
    default_target: False
    input:
        rules.compare_fit_modes.output,


rule benchmark_speed:
    input:
        grid=grid_seconds_record(),
    output:
        table=report(
            in_results("benchmarks/speed.md"), category="Benchmarks", caption="../report/speed.rst"
        ),
        json=in_results("benchmarks/speed.json"),
        figure=figure_path("benchmarks/speed_townsend_steps"),
    conda:
        ENV
    log:
        in_results("logs/benchmark_speed.log"),
    params:
        grid=grid_seconds_arg,
        out_dir=folder_of("json"),
        figure_format=FIGURE_FORMAT,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    shell:
        "gpal bench speed --out-dir {params.out_dir} {params.grid}"
        " --figure-format {params.figure_format} 2> {log}"


rule speed:
    default_target: False
    input:
        rules.benchmark_speed.output,
