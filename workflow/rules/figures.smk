"""Figures, drawn from the results database only."""


rule plot_surfaces:
    input:
        database=DATABASE,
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
    shell:
        "gpal plot surfaces --database {input.database} --out {output.figure} 2> {log}"


rule plot_boxplots:
    input:
        database=DATABASE,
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
    shell:
        "gpal plot boxplots --database {input.database} --surface {wildcards.surface}"
        " --out {output.figure} 2> {log}"


rule plot_examples:
    input:
        database=DATABASE,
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
        strategies=" ".join(active_strategies()),
    shell:
        "gpal plot examples --database {input.database} --surface {wildcards.surface}"
        " --strategy {params.strategies} --out {output.figures} 2> {log}"
