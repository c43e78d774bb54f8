"""The reproduction report: the paper's claims beside our measured results."""


rule plot_learning_curves:
    input:
        built=DATABASE_RECEIPT,
    output:
        figure=report(
            figure_path("figures/{surface}_learning_curves"),
            category="Reproduction",
            subcategory="{surface}",
            caption="../report/learning_curves.rst",
        ),
    conda:
        ENV
    log:
        in_results("logs/plot_learning_curves/{surface}.log"),
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        database=database_of("built"),
    shell:
        "gpal plot learning-curves --database {params.database} --surface {wildcards.surface}"
        " --out {output.figure} 2> {log}"


rule write_reproduction:
    input:
        built=DATABASE_RECEIPT,
        figures=expand(figure_path("figures/{surface}_learning_curves"), surface=config["surfaces"]),
    output:
        report=in_results("reproduction.md"),
        html=report(
            in_results("reproduction.html"),
            category="Reproduction",
            caption="../report/reproduction.rst",
        ),
        table=in_results("reproduction.csv"),
        headline=in_results("reproduction_headline.txt"),
        facts=RUN_FACTS,
    conda:
        ENV
    log:
        in_results("logs/write_reproduction.log"),
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        database=database_of("built"),
        figure_format=FIGURE_FORMAT,
    shell:
        "gpal report --database {params.database} --out {output.report} --csv {output.table}"
        " --headline {output.headline} --html {output.html} --facts {output.facts}"
        " --figure-format {params.figure_format} 2> {log}"


rule reproduction:
    default_target: False
    input:
        rules.write_reproduction.output,


rule report_contents:
    """Target of `snakemake --report results/report.html report_contents`: the run's
    results plus the benchmarks and animations config `report_extras` lists."""
    default_target: False
    input:
        traces=all_traces(),
        figures=figure_files(),
        sections=section_pages(),
        extras=report_extras(),
