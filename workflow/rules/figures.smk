"""Figures, drawn from the results database only."""


rule plot_surfaces:
    input:
        built=DATABASE_RECEIPT,
    output:
        figure=report(
            figure_path("figures/surfaces"), category="Surfaces", caption="../report/surfaces.rst"
        ),
    conda:
        ENV
    log:
        in_results("logs/plot_surfaces.log"),
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        database=database_of("built"),
    shell:
        "gpal plot surfaces --database {params.database} --out {output.figure} 2> {log}"


rule plot_boxplots:
    input:
        built=DATABASE_RECEIPT,
    output:
        figure=report(
            figure_path("figures/{surface}_boxplots"),
            category="Convergence",
            subcategory="{surface}",
            caption="../report/boxplots.rst",
        ),
    conda:
        ENV
    log:
        in_results("logs/plot_boxplots/{surface}.log"),
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        database=database_of("built"),
    shell:
        "gpal plot boxplots --database {params.database} --surface {wildcards.surface}"
        " --out {output.figure} 2> {log}"


rule plot_examples:
    input:
        built=DATABASE_RECEIPT,
    output:
        figures=report(
            expand(figure_path("figures/{{surface}}_{strategy}_example"), strategy=active_strategies()),
            category="Example trials",
            subcategory="{surface}",
            caption="../report/example.rst",
        ),
    conda:
        ENV
    log:
        in_results("logs/plot_examples/{surface}.log"),
    threads: 1
    resources:
        mem_mb=1500,
        runtime=15,
    params:
        database=database_of("built"),
        strategies=" ".join(active_strategies()),
    shell:
        "gpal plot examples --database {params.database} --surface {wildcards.surface}"
        " --strategy {params.strategies} --out {output.figures} 2> {log}"
