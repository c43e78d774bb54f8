"""`gpal bench`: the benchmarks."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gpal.cli.common import Subcommands, check_writable, fail


def cmd_bench_grid(args: argparse.Namespace) -> None:
    """Time a fresh clone's full pipeline run; write the record (and the README block)."""
    from gpal.benchmarks.grid import GridBenchError, readme_lines, run, write_record
    from gpal.report import replace_block

    out = Path(args.out)
    check_writable(out)
    start = f"<!-- {args.block}:start -->"
    if args.update_readme and start not in Path(args.update_readme).read_text():
        fail(f"{args.update_readme} has no {start} ... <!-- {args.block}:end --> block")
    extra = args.passed_on
    keep = Path(args.keep) if args.keep else None
    try:
        record = run(Path(args.repo), args.jobs, extra, keep, args.results_dir)
    except GridBenchError as err:
        fail(str(err))
    write_record(record, out)
    print(f"bench grid: {record['seconds']} s, {record['trials']} trials -> {out}", file=sys.stderr)
    if args.update_readme:
        replace_block(Path(args.update_readme), args.block, readme_lines(record))


def add_bench(sub: Subcommands) -> None:
    """`gpal bench`."""
    bench = sub.add_parser(
        "bench",
        help="benchmarks: `gpal bench grid [-- SNAKEMAKE ARGS]` times the full pipeline",
        epilog="Arguments after -- go to snakemake, e.g. -- --configfile fast.yaml",
    )
    bench.add_argument("kind", choices=("grid",))
    bench.add_argument("--repo", default=".", help="repository whose HEAD is cloned")
    bench.add_argument("--jobs", type=int, default=2, help="snakemake -j (default 2)")
    bench.add_argument("--out", default="results/benchmarks/grid_seconds.txt")
    bench.add_argument("--update-readme", metavar="README", help="rewrite its speed block")
    bench.add_argument(
        "--block", default="speed", help="with --update-readme: the block to rewrite (speed)"
    )
    bench.add_argument(
        "--results-dir",
        default="results",
        help="the run's results folder (its config's results_dir; default results)",
    )
    bench.add_argument("--keep", help="copy the clone's results folder here")
    bench.set_defaults(passed_on=[])  # gpal bench grid [options] -- SNAKEMAKE ARGS
    bench.set_defaults(func=cmd_bench_grid)
