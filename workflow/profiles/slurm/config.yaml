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
# maximum number of Slurm jobs queued/running at once
jobs: 8
# seconds to wait for output files to appear (shared file system latency)
latency-wait: 15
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
# finished job, capped at 180 s, back to 5 s whenever a job finishes)
slurm-init-seconds-before-status-checks: 5
# slurm-keep-successful-logs: true
# slurm-logdir: /some/where
