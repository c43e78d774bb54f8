# The workflow profile: Snakemake reads it by itself for every run from this folder
# (`profiles/default/` beside the Snakefile; `--workflow-profile none` skips it, and a
# flag on the command line beats a value here). It only makes the scheduler cheaper;
# which jobs run, and every trace, stay the same.
#
# Snakemake's job rate limiter (default 100/1s) wakes the scheduler one timespan after
# every scheduling round that leaves a job waiting, and every finished job starts one
# more such chain of wake-ups: while trials wait for the 2 cores, the rounds per second
# grow with the jobs done, and each round re-examines every waiting job. A timespan of 5 s runs a fifth of them; the run may then
# end up to 5 s after its last job. `gpal bench grid` records the scheduler's own CPU
# seconds per job (docs/fit_modes.md, "Where the default grid's time goes").
max-jobs-per-timespan: 100/5s
# Greedy job selection by priority (longest trials first) instead of an ILP solved at
# every round with a free core: the same choice for one-core jobs, at less cost.
scheduler: greedy
