"""`gpal bench`: the benchmarks, one subcommand each.

``gpal bench grid`` times a fresh clone's full pipeline (:mod:`gpal.benchmarks.grid`),
``gpal bench speed`` the fit modes on single trials (:mod:`gpal.benchmarks.speed_run`),
``gpal bench compare-fit-modes`` judges whether fast may stand in for paper
(:mod:`gpal.validation.compare`), ``gpal bench gradient`` times the fast fit's
closed-form gradient against autograd (:mod:`gpal.benchmarks.gradient`), ``gpal bench
dag`` Snakemake's planning of a run (:mod:`gpal.benchmarks.dag`) and ``gpal bench
animation`` the CPU of one `gpal animate` render (:mod:`gpal.benchmarks.animation`). They
measure; they never invent a number they did not measure.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gpal.cli.common import (
    DEFAULT_DATABASE,
    Parser,
    Subcommands,
    add_figure_format,
    check_writable,
    fail,
)


def cmd_bench_grid(args: argparse.Namespace) -> None:
    """Time a fresh clone's full pipeline run; write the record (and the README block)."""
    from gpal.benchmarks.grid import GridBenchError, readme_lines, run, write_record
    from gpal.studies.readme_blocks import replace_block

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
    print(
        f"bench grid: {record['seconds']} s, {record['trials']} trials, {record['cpu_seconds']} "
        f"CPU s in all, Snakemake's own {record['snakemake_cpu_seconds']} CPU s for "
        f"{record['jobs']} jobs ({record['snakemake_cpu_seconds_per_job']} s a job) -> {out}",
        file=sys.stderr,
    )
    if args.update_readme:
        replace_block(Path(args.update_readme), args.block, readme_lines(record))


def cmd_bench_speed(args: argparse.Namespace) -> None:
    """Time paper and fast trials as Snakemake jobs run them; write speed.md and .json."""
    from gpal.benchmarks.speed_run import run

    check_writable(args.out_dir / "speed.md")
    if args.grid_seconds is not None and not args.grid_seconds.is_file():
        fail(
            f"--grid-seconds {args.grid_seconds} does not exist: pass the record "
            "`gpal bench grid` wrote, or leave the option out"
        )
    report = run(args.out_dir, args.grid_seconds, args.seed, args.figure_format)
    for name, t in report["targets"].items():  # type: ignore[union-attr]
        print(f"{name}: {t['value']:.3g} (target {t['target']}, met: {t['met']})", file=sys.stderr)


def cmd_bench_compare_fit_modes(args: argparse.Namespace) -> None:
    """Judge paired paper/fast traces by the four-part rule of docs/fit_modes.md."""
    from gpal.data.raw import mirror_dir
    from gpal.validation.compare import run
    from gpal.validation.traces import facts_from_files, find_traces, index_traces

    if args.traces_dir is not None and not args.traces_dir.is_dir():
        fail(f"--traces-dir {args.traces_dir} is not a folder: pass the folder of fit=MODE/ traces")
    given = [*(args.traces or []), *(args.shadow or []), *(args.claims or [])]
    missing = [str(p) for p in given if not p.exists()]
    if missing:
        fail(f"input(s) missing: {', '.join(missing[:3])}: build them first or fix the paths")
    check_writable(args.out_dir / "fast_vs_paper.md")
    index = find_traces(args.traces_dir) if args.traces_dir else index_traces(args.traces)
    facts = facts_from_files(args.surfaces, args.surfaces_dir, mirror_dir(args.raw_dir))
    claims = tuple(args.claims) if args.claims else None
    verdict = run(
        index, args.out_dir, facts, args.min_settled, args.shadow, claims, args.figure_format
    )
    print(verdict.line(), file=sys.stderr)


def cmd_bench_gradient(args: argparse.Namespace) -> None:
    """Time the fast fit's closed-form gradient against autograd; write the table."""
    from gpal.benchmarks.gradient import SIZES, run

    check_writable(args.out)
    table = run(args.out, args.sizes or SIZES)
    print(table.to_string(index=False))
    print(f"bench gradient: {len(table)} sizes -> {args.out}", file=sys.stderr)


def cmd_bench_lapack(args: argparse.Namespace) -> None:
    """Time the refit's LAPACK calls through torch and SciPy, and a dense refit's
    iteration against them; write the page."""
    from gpal.benchmarks.lapack import markdown, run

    check_writable(args.out)
    record = run(args.out)
    print(markdown(record))
    print(f"bench lapack: -> {args.out} (and .json)", file=sys.stderr)


def cmd_bench_startup(args: argparse.Namespace) -> None:
    """Time a trial process outside its loop against `import torch, gpytorch`; write it."""
    from gpal.benchmarks.startup import markdown, run

    check_writable(args.out)
    if args.surface_file is not None and not args.surface_file.is_file():
        fail(f"--surface-file {args.surface_file} does not exist: build it or leave it out")
    record = run(args.out, args.surface_file, args.repeats)
    print(markdown(record))
    print(f"bench startup: -> {args.out} (and .json)", file=sys.stderr)


def cmd_bench_dag(args: argparse.Namespace) -> None:
    """Time Snakemake's planning of studies of several sizes; write the table."""
    from gpal.benchmarks.dag import SIZES, run

    check_writable(args.out)
    if not (args.repo / "Snakefile").is_file():
        fail(f"--repo {args.repo} holds no Snakefile: pass the repository's folder")
    table = run(args.repo, args.out, args.sizes or SIZES)
    print(table.to_string(index=False))
    print(f"bench dag: {len(table)} sizes -> {args.out}", file=sys.stderr)


def cmd_bench_animation(args: argparse.Namespace) -> None:
    """Render one trial as `gpal animate` does; print and write its CPU seconds per phase."""
    from gpal.benchmarks.animation import run, summary
    from gpal.database.read import connect_read_only

    if (args.horizon is None) != (args.seed is None):
        fail("--horizon and --seed go together: give both (one trial) or neither (the best)")
    if not Path(args.database).is_file():
        fail(f"--database {args.database} does not exist: build the run's database first")
    check_writable(args.out)
    with connect_read_only(Path(args.database)) as con:
        record = run(con, args.surface, args.strategy, args.out, args.horizon, args.seed)
    print(summary(record))
    print(f"bench animation: -> {args.out}", file=sys.stderr)


def _add_grid(bench: Subcommands) -> None:
    grid = bench.add_parser(
        "grid",
        help="time a fresh clone's full pipeline: `gpal bench grid [-- SNAKEMAKE ARGS]`",
        epilog="Arguments after -- go to snakemake, e.g. -- --configfile fast.yaml",
    )
    grid.add_argument("--repo", default=".", help="repository whose HEAD is cloned")
    grid.add_argument("--jobs", type=int, default=2, help="snakemake -j (default 2)")
    grid.add_argument("--out", default="results/benchmarks/grid_seconds.txt")
    grid.add_argument("--update-readme", metavar="README", help="rewrite its speed block")
    grid.add_argument(
        "--block", default="speed", help="with --update-readme: the block to rewrite (speed)"
    )
    grid.add_argument(
        "--results-dir",
        default="results",
        help="the run's results folder (its config's results_dir; default results)",
    )
    grid.add_argument("--keep", help="copy the clone's results folder here")
    grid.set_defaults(passed_on=[])  # gpal bench grid [options] -- SNAKEMAKE ARGS
    grid.set_defaults(func=cmd_bench_grid)


def _add_speed(bench: Subcommands) -> None:
    speed = bench.add_parser(
        "speed",
        help="paper vs fast on single trials: time per step, imports, peak memory",
    )
    speed.add_argument(
        "--out-dir",
        type=Path,
        default=Path("results/benchmarks"),
        help="folder for speed.md, speed.json and the figure",
    )
    add_figure_format(speed, "its figure, speed_townsend_steps.*")
    speed.add_argument(
        "--grid-seconds", type=Path, help="file with the pipeline's measured full-grid time"
    )
    speed.add_argument("--seed", type=int, default=0)
    speed.set_defaults(func=cmd_bench_speed)


def _add_compare_fit_modes(bench: Subcommands) -> None:
    from gpal.database.metrics import MIN_SETTLED

    compare = bench.add_parser(
        "compare-fit-modes",
        help="may fit: fast stand in for fit: paper? (the rule of docs/fit_modes.md)",
        epilog="e.g. gpal bench compare-fit-modes --traces-dir results/validation "
        "--out-dir results/benchmarks --surfaces-dir data/surfaces",
    )
    source = compare.add_mutually_exclusive_group(required=True)
    source.add_argument("--traces-dir", type=Path, help="folder holding fit={mode}/... traces")
    source.add_argument("--traces", type=Path, nargs="+", help="the trace files themselves")
    compare.add_argument("--out-dir", required=True, type=Path)
    compare.add_argument("--surfaces", type=Path, nargs="*", default=[], help="surface files")
    compare.add_argument("--surfaces-dir", type=Path, help="folder of {surface}.parquet files")
    compare.add_argument(
        "--raw-dir",
        type=Path,
        help="raw LAMP/DEM folder (default $GPAL_RAW_MIRROR), for lunar surfaces given by no "
        "surface file",
    )
    compare.add_argument("--min-settled", type=int, default=MIN_SETTLED)
    compare.add_argument("--shadow", type=Path, nargs="*", help="shadow-fit tables (part 4)")
    compare.add_argument(
        "--claims",
        type=Path,
        nargs=2,
        metavar=("PAPER_CSV", "FAST_CSV"),
        help="reproduction tables of the grid in paper and in fast mode (part 3)",
    )
    add_figure_format(compare, "its figures, fast_vs_paper_{cells,shadow}.*")
    compare.set_defaults(func=cmd_bench_compare_fit_modes)


def _add_page_out(parser: argparse.ArgumentParser, name: str, beside: str) -> None:
    """A benchmark's ``--out``: the Markdown page it writes (results/benchmarks/NAME.md by
    default) and, in words, what it writes beside the page."""
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(f"results/benchmarks/{name}.md"),
        help=f"Markdown page to write ({beside})",
    )


def _add_gradient(bench: Subcommands) -> None:
    gradient = bench.add_parser(
        "gradient", help="the fast fit's closed-form gradient timed against torch autograd"
    )
    _add_page_out(gradient, "gradient", "and its .csv beside it")
    gradient.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        help="training-set sizes to time (default: the trials' sizes, "
        "gpal.benchmarks.gradient.SIZES)",
    )
    gradient.set_defaults(func=cmd_bench_gradient)


def _add_lapack(bench: Subcommands) -> None:
    lapack = bench.add_parser(
        "lapack",
        help="the refit's Cholesky + inverse through torch (MKL) and SciPy (OpenBLAS), and "
        "a dense refit's Adam iteration against those calls alone",
    )
    _add_page_out(lapack, "lapack", "and its .json beside it")
    lapack.set_defaults(func=cmd_bench_lapack)


def _add_startup(bench: Subcommands) -> None:
    startup = bench.add_parser(
        "startup",
        help="a trial process's CPU outside its loop against `import torch, gpytorch`",
    )
    _add_page_out(startup, "startup", "and its .json beside it")
    startup.add_argument(
        "--surface-file",
        type=Path,
        help="the parabola's gridded surface, read as a pipeline job reads it (default: "
        "built by the trial)",
    )
    startup.add_argument("--repeats", type=int, default=3, help="runs of each command")
    startup.set_defaults(func=cmd_bench_startup)


def _add_dag(bench: Subcommands) -> None:
    dag = bench.add_parser(
        "dag", help="how long `snakemake -n` takes to plan a study of N trials (the trial cap)"
    )
    dag.add_argument("--repo", type=Path, default=Path("."), help="repository whose workflow")
    _add_page_out(dag, "dag", "and its .csv beside it")
    dag.add_argument(
        "--sizes", type=int, nargs="+", help="trials per study (default: gpal.benchmarks.dag.SIZES)"
    )
    dag.set_defaults(func=cmd_bench_dag)


def _add_animation(bench: Subcommands) -> None:
    animation = bench.add_parser(
        "animation",
        help="the CPU seconds of one `gpal animate` render (at most "
        "gpal.figures.animate.MAX_FRAMES frames): replay, draw, encode",
        epilog="e.g. gpal bench animation --database results/gpal.duckdb --surface parabola "
        "--strategy gpal",
    )
    animation.add_argument("--database", default=DEFAULT_DATABASE)
    animation.add_argument("--surface", required=True)
    animation.add_argument("--strategy", default="gpal")
    animation.add_argument("--horizon", help="with --seed: this trial (default: the best trial)")
    animation.add_argument("--seed", type=int, help="with --horizon: this trial")
    _add_page_out(animation, "animation", "its .json record and the .gif beside it")
    animation.set_defaults(func=cmd_bench_animation)


def add_bench(sub: Subcommands) -> None:
    """`gpal bench grid | speed | compare-fit-modes | gradient | dag | animation`."""
    bench = sub.add_parser(
        "bench",
        help="benchmarks: `gpal bench grid [-- SNAKEMAKE ARGS]` times the full pipeline, "
        "`speed` the fit modes, `compare-fit-modes` judges fast against paper, `gradient` the "
        "fast fit's gradient against autograd, `dag` Snakemake's planning time per study "
        "size, `animation` the CPU of one `gpal animate` render",
    )
    kinds = bench.add_subparsers(dest="kind", required=True, parser_class=Parser)
    _add_grid(kinds)
    _add_speed(kinds)
    _add_compare_fit_modes(kinds)
    _add_gradient(kinds)
    _add_lapack(kinds)
    _add_startup(kinds)
    _add_dag(kinds)
    _add_animation(kinds)
