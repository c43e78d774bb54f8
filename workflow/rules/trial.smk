"""The one trial rule that every strategy rule derives from with `use rule ... as`.

It has no output of its own, so it never runs; each strategy file under
rules/strategies/ names its output pattern and strategy.
"""


rule trial_template:
    input:
        surface=SURFACE_FILE,
    conda:
        ENV
    log:
        in_results("logs/trial_template.log"),
    threads: 1
    priority: trial_priority
    resources:
        mem_mb=1000,
        runtime=trial_runtime,
    params:
        strategy="",
        settings="{}",
        fit="",
        plugin="",
    shell:
        "OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 gpal trial"
        " --surface {wildcards.surface} --surface-file {input.surface}"
        " --strategy {params.strategy} --horizon {wildcards.horizon} --seed {wildcards.seed}"
        " --fit {params.fit} --settings-json {params.settings:q} {params.plugin}"
        " --out {output.trace} 2> {log}"
