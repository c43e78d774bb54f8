"""The follow-up study's section (arXiv 2411.00137): findings, mean tables, figures.

Built by `all` when `report_sections` lists `followup` (workflow/config_followup.yaml),
or as the target `snakemake -j2 followup`; it reads the results database only.
"""


rule plot_followup_curves:
    input:
        built=DATABASE_RECEIPT,
    output:
        figure=report(
            FOLLOWUP_FIGURE,
            category="Follow-up study",
            subcategory="{surface}",
            caption="../report/followup_curves.rst",
        ),
    conda:
        ENV
    log:
        in_results("logs/plot_followup_curves/{surface}.log"),
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        database=database_of("built"),
    shell:
        "gpal plot followup-curves --database {params.database} --surface {wildcards.surface}"
        " --out {output.figure} 2> {log}"


rule write_followup:
    input:
        built=DATABASE_RECEIPT,
        figures=expand(FOLLOWUP_FIGURE, surface=config["surfaces"]),
    output:
        report=in_results("followup.md"),
        html=report(
            in_results("followup.html"), category="Follow-up study", caption="../report/followup.rst"
        ),
        table=in_results("followup.csv"),
        headline=in_results("followup_headline.txt"),
    conda:
        ENV
    log:
        in_results("logs/write_followup.log"),
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        database=database_of("built"),
        figures=followup_figure_args,
    shell:
        "gpal followup --database {params.database} --out {output.report} --csv {output.table}"
        " --headline {output.headline} --html {output.html} {params.figures} 2> {log}"


rule followup:
    default_target: False
    input:
        rules.write_followup.output,
