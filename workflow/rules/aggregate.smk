"""The results database and its exported tables, from the declared traces only."""


rule check_traces:
    input:
        traces=all_traces(),
    output:
        flag=in_results("checks/traces_ok.txt"),
    conda:
        ENV
    log:
        in_results("logs/check_traces.log"),
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "gpal check-traces {input.traces} --out {output.flag} 2> {log}"


rule build_database:
    input:
        checked=rules.check_traces.output.flag,  # never build tables from bad traces
        traces=all_traces(),
        surfaces=surface_files(),
    output:
        # the receipt, not the database: Snakemake deletes a job's outputs before it runs
        # (and after it fails), and the last good database stays readable until
        # `gpal build-db` has verified the next one and renamed it into place
        receipt=DATABASE_RECEIPT,
        summary_csv=in_results("tables/summary.csv"),
        summary_md=in_results("tables/summary.md"),
        summary_html=report(
            in_results("tables/summary.html"), category="Tables", caption="../report/summary.rst"
        ),
        metrics_csv=in_results("tables/metrics.csv"),
        metrics_html=report(
            in_results("tables/metrics.html"), category="Tables", caption="../report/metrics.rst"
        ),
    conda:
        ENV
    log:
        in_results("logs/build_database.log"),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=20,
    params:
        database=database_of("receipt"),
        min_settled=config["metrics"]["min_settled"],
        expected=expected_settings(),
        tables=folder_of("summary_csv"),
    shell:
        "gpal build-db --traces {input.traces} --surfaces {input.surfaces}"
        " --min-settled {params.min_settled} --expect-settings {params.expected:q}"
        " --out {params.database} --receipt {output.receipt}"
        " --tables {params.tables} 2> {log}"
