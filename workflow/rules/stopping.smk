"""Stopping rules on the run's traces: `snakemake -j2 stopping` (not part of `all`).

No trial is run: `gpal stopping` applies every rule to every trace in the database and
compares each stop with the truth-based convergence (docs/stopping.md).
"""


rule write_stopping:
    input:
        built=DATABASE_RECEIPT,
    output:
        report=in_results("stopping.md"),
        table=in_results("stopping.csv"),
        trials=in_results("stopping_trials.csv"),
        figure=figure_path("figures/stopping_lag_excess"),
    conda:
        ENV
    log:
        in_results("logs/write_stopping.log"),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    params:
        database=database_of("built"),
        settings=stopping_settings(),
    shell:
        "gpal stopping --database {params.database} --settings-json {params.settings:q}"
        " --out {output.report} --csv {output.table} --trials-csv {output.trials}"
        " --figure {output.figure} 2> {log}"


rule stopping:
    default_target: False
    input:
        rules.write_stopping.output,
