"""Animated example trials: `snakemake -j2 animations` (not part of `all`)."""


rule animate_examples:
    input:
        built=DATABASE_RECEIPT,
    output:
        gifs=expand(in_results("animations/{{surface}}_{strategy}.gif"), strategy=active_strategies()),
        pages=report(
            expand(
                in_results("animations/{{surface}}_{strategy}.html"), strategy=active_strategies()
            ),
            category="Animations",
            subcategory="{surface}",
            caption="../report/animation.rst",
        ),
    conda:
        ENV
    log:
        in_results("logs/animate_examples/{surface}.log"),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    params:
        database=database_of("built"),
        strategies=" ".join(active_strategies()),
    shell:
        "gpal animate --database {params.database} --surface {wildcards.surface}"
        " --strategy {params.strategies} --out {output.gifs} --html {output.pages} 2> {log}"


rule animations:
    default_target: False
    input:
        animation_files(),
