#!/usr/bin/env bash
# tests/slurm/run_proof.sh -- run tests/slurm/Snakefile through Slurm with
# the profile workflow/profiles/slurm and check the result.
#
#   tests/slurm/run_proof.sh [--up] [WORKDIR]
#
#   --up      bring the cluster up with .ci/slurm-up first and tear it down
#             with .ci/slurm-down on exit (otherwise it must already be up)
#   WORKDIR   where the workflow runs (default: a fresh mktemp dir); outputs
#             land in WORKDIR/proof/, Slurm logs in WORKDIR/.snakemake/slurm_logs/
#
# Uses $SNAKEMAKE if set, else `snakemake` on PATH, else `python3 -m snakemake`.
# Exits 0 and prints "slurm proof: PASSED" when all three jobs ran as Slurm
# jobs and produced the expected files; non-zero with a reason otherwise.
set -uo pipefail
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)

UP=0
if [ "${1:-}" = "--up" ]; then UP=1; shift; fi
WORK=${1:-$(mktemp -d /tmp/gpal-slurm-proof.XXXXXX)}
mkdir -p "$WORK"

fail() { echo "slurm proof: FAILED: $*" >&2; exit 1; }

if [ "$UP" = 1 ]; then
    trap '"$REPO/.ci/slurm-down" >/dev/null' EXIT
    "$REPO/.ci/slurm-up" || fail "slurm-up failed"
fi
command -v sinfo >/dev/null || fail "sinfo not found (run .ci/slurm-up first)"
sinfo -h >/dev/null 2>&1 || fail "no Slurm controller answering (run .ci/slurm-up first)"

if [ -n "${SNAKEMAKE:-}" ]; then
    read -r -a SMK <<<"$SNAKEMAKE"
elif command -v snakemake >/dev/null; then
    SMK=(snakemake)
else
    SMK=(python3 -m snakemake)
fi

echo "slurm proof: running in $WORK"
start=$(date +%s)
"${SMK[@]}" \
    --snakefile "$HERE/Snakefile" \
    --directory "$WORK" \
    --profile "$REPO/workflow/profiles/slurm" \
    --slurm-keep-successful-logs \
    >"$WORK/snakemake.out" 2>&1
rc=$?
secs=$(( $(date +%s) - start ))
if [ $rc -ne 0 ]; then
    tail -n 40 "$WORK/snakemake.out" >&2
    fail "snakemake exited $rc after ${secs}s (full output: $WORK/snakemake.out)"
fi

for s in a b; do
    f="$WORK/proof/part_$s.txt"
    [ -s "$f" ] || fail "missing $f"
    grep -Eq "^sample=$s slurm_job_id=[0-9]+ " "$f" || fail "$f not written by a Slurm job: $(cat "$f")"
done
sum="$WORK/proof/summary.txt"
[ -s "$sum" ] || fail "missing $sum"
[ "$(grep -c '^sample=' "$sum")" = 2 ] || fail "$sum does not aggregate both parts"
grep -Eq '^aggregate slurm_job_id=[0-9]+$' "$sum" || fail "aggregate did not run as a Slurm job"

nsub=$(grep -c "Job .* has been submitted with SLURM jobid" "$WORK/snakemake.out")
[ "$nsub" = 3 ] || fail "expected 3 sbatch submissions, snakemake reported $nsub"
nlogs=$(find "$WORK/.snakemake/slurm_logs" -name '*.log' 2>/dev/null | wc -l)
[ "$nlogs" = 3 ] || fail "expected 3 logs under $WORK/.snakemake/slurm_logs, found $nlogs"

echo "slurm proof: 3 Slurm jobs, ${secs}s; logs:"
find "$WORK/.snakemake/slurm_logs" -name '*.log' | sed "s|^$WORK/|  |" | sort
echo "slurm proof: PASSED"
