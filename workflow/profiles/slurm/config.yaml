# Snakemake 9 profile: run every job through snakemake-executor-plugin-slurm.
#
#   snakemake --profile workflow/profiles/slurm ...   (or --workflow-profile)
#
# Partition / account come from the environment, evaluated when the profile
# is read (YTE templating, see __use_yte__ below):
#   GPAL_SLURM_PARTITION  sbatch -p   (default: debug, the partition that
#                                      .ci/slurm-up creates)
#   GPAL_SLURM_ACCOUNT    sbatch -A   (default: unset -> no slurm_account
#                                      resource; the plugin then tries to
#                                      guess one with `sacct`, which fails on
#                                      a cluster without accounting -- it logs
#                                      "Unable to guess SLURM account. Trying
#                                      to proceed without." -- and submits
#                                      without -A).  When set, the plugin
#                                      validates it with sacctmgr/sshare
#                                      (skipped with a warning when both come
#                                      back empty, as on the local cluster).
#
# Environment: the plugin submits with `sbatch --export=ALL`, so every job
# inherits the submitting shell's environment -- PATH (the virtualenv whose
# `gpal` the rules call), GPAL_RAW_MIRROR (rule obtain_raw) -- and runs
# Snakemake's job step with the submitting interpreter.  Activate the
# environment before `snakemake --profile workflow/profiles/slurm`; on a real
# cluster the repository, the venv and the mirror must sit on a file system
# the compute nodes share.
#
# Resources: each rule declares threads (-> --cpus-per-task), mem_mb (--mem)
# and runtime in minutes (-t) in workflow/rules/; the default-resources below
# only cover rules that declare none.  Change one rule's request with e.g.
#   --set-resources trial_gpal:runtime=120 trial_gpal:mem_mb=2000
#
# Job status: the local .ci/slurm-up cluster has no accounting database, so
# `sacct` answers "Slurm accounting storage is disabled".  Plugin 2.8 can
# poll with `squeue --states=all` instead (slurm-status-command: squeue); it
# keeps doing so only while the cluster's MinJobAge is >= 3 x
# slurm-init-seconds-before-status-checks (slurm-up sets MinJobAge=600),
# otherwise it switches back to sacct by itself.  On a real cluster with
# slurmdbd either command works.
#
# Logs (verified with plugin 2.8.0): each Slurm job writes its stdout/stderr
# to   <working dir>/.snakemake/slurm_logs/rule_<rule>/<wildcards>/<slurm job id>.log
# (group jobs: group_<name>/...; <wildcards> is empty for rules without
# wildcards, e.g. rule_all_done/<id>.log).  <working dir> is the directory
# Snakemake runs in (--directory, if given).  The plugin DELETES the log of a
# job that succeeded; logs of failed jobs are kept and named in the error
# message.  Add --slurm-keep-successful-logs (or uncomment below) to keep all;
# --slurm-logdir DIR moves them; logs older than 10 days are removed at start
# (--slurm-delete-logfiles-older-than).  Snakemake's own log is still
# .snakemake/log/<timestamp>.snakemake.log.
__use_yte__: true
__definitions__:
  - import os

executor: slurm
# Slurm jobs queued or running at once (override with --jobs N; on a real
# cluster, e.g. --jobs 100 for the 192 trials).  Every job asks for 1 CPU and
# at most 2000 MB (the rules' threads/resources), so each one fits the
# 2-CPU node of .ci/slurm-up; the jobs beyond the node's 2 CPUs wait in the
# Slurm queue and start the moment a CPU frees up.  Keeping only 2 jobs in
# flight would instead leave each CPU idle until Snakemake's next status poll
# (>= 12 s apart): measured on the tiny config, --jobs 2 took 368 s, 8 took 199 s.
jobs: 8
# seconds to wait for a finished job's output files to appear on the submit
# host (shared file system latency); costs nothing when they are already there
latency-wait: 30
printshellcmds: true

default-resources:
  # repr(): the value is evaluated as a Python expression by Snakemake, so
  # pass it as a quoted string literal.
  slurm_partition: ?repr(os.environ.get("GPAL_SLURM_PARTITION") or "debug")
  ?if os.environ.get("GPAL_SLURM_ACCOUNT"):
    slurm_account: ?repr(os.environ["GPAL_SLURM_ACCOUNT"])
  # minutes (sbatch -t)
  runtime: 30
  # MB (sbatch --mem)
  mem_mb: 1000
  # sbatch --cpus-per-task.  An explicit cpus_per_task resource beats a
  # rule's `threads:` in the plugin, so a constant 1 here would pin every
  # multi-threaded rule to one CPU; `threads` gives 1 for ordinary rules and
  # the rule's thread count otherwise (the local node has only 2 CPUs).
  cpus_per_task: threads

# --- executor plugin settings (CLI: --slurm-<name>) --------------------------
slurm-status-command: squeue
# first status poll after 5 s instead of 40 s (then +10 s per poll without a
# finished job, capped at 180 s, back to 5 s whenever a job finishes).  The
# test (tests/test_slurm.py) passes --slurm-init-seconds-before-status-checks 1,
# the plugin's minimum; MinJobAge must stay >= 3 x this value for squeue.
slurm-init-seconds-before-status-checks: 5
# slurm-keep-successful-logs: true
# slurm-logdir: /some/where
