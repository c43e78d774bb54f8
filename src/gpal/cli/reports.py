"""What is made from the database: `gpal plot`, `gpal animate`, `gpal report`,
`gpal followup` and `gpal stopping`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gpal.cli.common import (
    DEFAULT_DATABASE,
    Subcommands,
    add_figure_format,
    check_figure,
    check_writable,
    fail,
)


def cmd_plot(args: argparse.Namespace) -> None:
    from gpal.database.read import connect_read_only
    from gpal.figures import plots as plotting

    for out in args.out:
        check_figure(Path(out), "--out")
    with connect_read_only(Path(args.database)) as con:
        if args.kind == "surfaces":
            plotting.plot_surfaces(con, Path(args.out[0]))
        elif args.kind == "learning-curves":
            plotting.plot_learning_curves(con, args.surface, Path(args.out[0]))
        elif args.kind == "boxplots":
            plotting.plot_boxplots(con, args.surface, Path(args.out[0]))
        elif args.kind == "followup-curves":
            from gpal.studies.followup.claims import label
            from gpal.studies.followup.figures import plot_mean_nrmse_curves

            plot_mean_nrmse_curves(con, args.surface, Path(args.out[0]), label)
        else:
            if len(args.strategy) != len(args.out):
                fail("plot examples needs one --out per --strategy")
            for strategy, out in zip(args.strategy, args.out, strict=True):
                plotting.plot_example(con, args.surface, strategy, Path(out))
    print(f"figures: {' '.join(args.out)}", file=sys.stderr)


def cmd_animate(args: argparse.Namespace) -> None:
    """Render trials as GIFs (and, with --html, a page showing each)."""
    from gpal.database.read import connect_read_only
    from gpal.figures.animate import animate_trial, frame_steps, stderr_line, write_page

    if len(args.strategy) != len(args.out):
        fail("animate needs one --out per --strategy")
    if args.html and len(args.html) != len(args.out):
        fail("animate needs one --html per --out, or none")
    if (args.horizon is None) != (args.seed is None):
        fail("--horizon and --seed go together: give both (one trial) or neither (the best)")
    if args.max_frames < 2:
        fail(f"--max-frames {args.max_frames} must be at least 2")
    for out in [*args.out, *(args.html or [])]:
        check_writable(Path(out))
    with connect_read_only(Path(args.database)) as con:
        for k, (strategy, out) in enumerate(zip(args.strategy, args.out, strict=True)):
            rendered = animate_trial(
                con, args.surface, strategy, Path(out), args.horizon, args.seed,
                args.max_frames, args.fps, progress=stderr_line,
            )  # fmt: skip
            horizon, seed, frames = rendered.horizon, rendered.seed, rendered.frames
            cpu = ", ".join(f"{k} {v:.1f}" for k, v in rendered.cpu_seconds.items())
            print(f"animation: {out} ({frames} frames; CPU s: {cpu})", file=sys.stderr)
            if args.html:
                samples = con.execute(
                    "SELECT samples_total FROM metrics WHERE surface = ? AND strategy = ? "
                    "AND horizon = ? AND seed = ?",
                    [args.surface, strategy, horizon, seed],
                ).fetchone()
                total = int(samples[0]) if samples else frames
                shown = (
                    "every sample"
                    if len(frame_steps(total, args.max_frames)) == total
                    else (f"{frames} evenly spaced samples of {total}")
                )
                write_page(
                    Path(out),
                    Path(args.html[k]),
                    f"{args.surface}: {strategy}, horizon {horizon}, seed {seed}",
                    f"One frame per sample ({shown}); maps recomputed from the trace's "
                    "recorded hyperparameters, no refit.",
                )


def cmd_report(args: argparse.Namespace) -> None:
    from gpal.studies.paper.report import write_report
    from gpal.studies.readme_blocks import update_readme

    out = Path(args.out)  # every output goes where an option says, or beside --out
    args.csv = args.csv or str(out.with_suffix(".csv"))
    args.headline = args.headline or str(out.with_name(f"{out.stem}_headline.txt"))
    if args.update_readme:
        update_readme(Path(args.update_readme), Path(args.headline), args.block)
        print(
            f"{args.update_readme}: block {args.block!r} updated from {args.headline}",
            file=sys.stderr,
        )
        return
    if args.choices_database and not args.reference_database:
        raise SystemExit(
            "gpal report: --choices-database re-checks the claims only the authors' scripts "
            "reproduce: give --reference-database too"
        )
    extra = {
        "out_html": args.html,
        "out_facts": args.facts,
        "reference": args.reference_database,
        "choices": args.choices_database,
    }
    write_report(
        Path(args.database),
        Path(args.out),
        Path(args.csv),
        Path(args.headline),
        **{key: Path(value) for key, value in extra.items() if value},
        figures=not args.no_figures,
        figure_format=args.figure_format,
    )
    written = [args.out, args.csv, args.headline, args.html, args.facts]
    written = [path for path in written if path]
    print(f"report: {', '.join(written)}", file=sys.stderr)


def cmd_followup(args: argparse.Namespace) -> None:
    """The follow-up study's section: findings, tables and figures, from the database."""
    from gpal.studies.followup.report import write_followup

    outputs = [args.out, args.csv, args.headline, *filter(None, [args.html])]
    for out in outputs:
        check_writable(Path(out))
    figures = {surface: Path(path) for surface, path in args.figure or []}
    write_followup(
        Path(args.database),
        Path(args.out),
        Path(args.csv),
        Path(args.headline),
        Path(args.html) if args.html else None,
        figures,
        Path(args.reference_database) if args.reference_database else None,
    )
    print(f"follow-up: {', '.join(outputs)}", file=sys.stderr)


def cmd_stopping(args: argparse.Namespace) -> None:
    """Evaluate every stopping rule on the database's traces and write the report."""
    from gpal.config.settings import SettingsError, check_stopping_section
    from gpal.stopping.report import write_stopping_report

    outputs = (args.out, args.csv, args.trials_csv, args.figure)
    for out in outputs[:-1]:
        check_writable(Path(out))
    check_figure(Path(args.figure), "--figure")
    try:
        settings = json.loads(args.settings_json) if args.settings_json else {}
    except json.JSONDecodeError as err:
        fail(f"--settings-json is not valid JSON ({err.msg}): pass the config's stopping section")
    try:
        check_stopping_section(settings)
    except SettingsError as err:
        fail(str(err))
    write_stopping_report(Path(args.database), settings, *map(Path, outputs))
    print(f"stopping: {', '.join(outputs)}", file=sys.stderr)


def add_plot(sub: Subcommands) -> None:
    """`gpal plot`."""
    plot = sub.add_parser("plot", help="draw one figure from the database")
    plot.add_argument(
        "kind",
        choices=("surfaces", "boxplots", "examples", "learning-curves", "followup-curves"),
    )
    plot.add_argument("--database", required=True)
    plot.add_argument("--surface")
    plot.add_argument("--strategy", nargs="+", default=[], help="examples: one per figure")
    plot.add_argument(
        "--out", nargs="+", required=True, help="figure file(s), each in the format of its suffix"
    )
    plot.set_defaults(func=cmd_plot)


def add_animate(sub: Subcommands) -> None:
    """`gpal animate`."""
    animate = sub.add_parser(
        "animate",
        help="render trials as GIFs: path, posterior mean and variance, RMSE per sample",
    )
    animate.add_argument("--database", default=DEFAULT_DATABASE)
    animate.add_argument("--surface", required=True)
    animate.add_argument("--strategy", nargs="+", required=True, help="one GIF per strategy")
    animate.add_argument("--out", nargs="+", required=True, help="GIF file(s), one per strategy")
    animate.add_argument("--html", nargs="+", help="also a page showing each GIF (for reports)")
    animate.add_argument("--horizon", help="with --seed: this trial (default: the best trial)")
    animate.add_argument("--seed", type=int, help="with --horizon: this trial")
    animate.add_argument(
        "--max-frames",
        type=int,
        default=120,
        help="longer trials get this many evenly spaced frames (default 120)",
    )
    animate.add_argument("--fps", type=int, default=8, help="frames per second (default 8)")
    animate.set_defaults(func=cmd_animate)


def add_report(sub: Subcommands) -> None:
    """`gpal report`."""
    report = sub.add_parser("report", help="the reproduction report (claims vs our results)")
    report.add_argument("--database", default=DEFAULT_DATABASE)
    report.add_argument("--out", default="results/reproduction.md")
    report.add_argument("--csv", help="the claims as CSV (default: beside --out, NAME.csv)")
    report.add_argument(
        "--headline", help="its headline lines (default: beside --out, NAME_headline.txt)"
    )
    report.add_argument("--html", help="also write the report as a self-contained HTML page")
    report.add_argument(
        "--facts", help="also write the run's facts (fit mode, trials, commit, date) as JSON"
    )
    report.add_argument(
        "--reference-database",
        help="the authors' scripts' database (target reference): adds their column and causes",
    )
    report.add_argument(
        "--choices-database",
        help="gpal's run with the scripts' choices (workflow/config_scripts_choices.yaml): "
        "re-checks the claims only the scripts reproduce",
    )
    report.add_argument(
        "--no-figures", action="store_true", help="leave out the learning-curve figures"
    )
    add_figure_format(report, "the learning-curve figures it shows")
    report.add_argument(
        "--update-readme", metavar="README", help="only rewrite README's headline block"
    )
    report.add_argument(
        "--block",
        default="headline",
        help="with --update-readme: the block <!-- BLOCK:start --> ... <!-- BLOCK:end -->",
    )
    report.set_defaults(func=cmd_report)


def add_followup(sub: Subcommands) -> None:
    """`gpal followup`."""
    followup = sub.add_parser(
        "followup", help="the follow-up study's section (arXiv 2411.00137) from the database"
    )
    followup.add_argument("--database", default=DEFAULT_DATABASE)
    followup.add_argument("--out", required=True, help="Markdown section to write")
    followup.add_argument("--csv", required=True, help="the findings as CSV")
    followup.add_argument("--headline", required=True, help="its headline lines")
    followup.add_argument("--html", help="also the section as a self-contained HTML page")
    followup.add_argument(
        "--figure",
        nargs=2,
        action="append",
        metavar=("SURFACE", "FIGURE"),
        help="a surface's mean-NRMSE figure to show under its table (repeatable)",
    )
    followup.add_argument(
        "--reference-database",
        help="database of the authors' scripts on the same design (target reference): adds "
        "the authors' scripts column, the reference causes and side-by-side tables",
    )
    followup.set_defaults(func=cmd_followup)


def add_stopping(sub: Subcommands) -> None:
    """`gpal stopping`."""
    stopping = sub.add_parser(
        "stopping", help="every stopping rule on every trace of the database, against the truth"
    )
    stopping.add_argument("--database", default=DEFAULT_DATABASE)
    stopping.add_argument(
        "--settings-json", help="JSON: the config's stopping section (rules, evaluation)"
    )
    stopping.add_argument("--out", default="results/stopping.md")
    stopping.add_argument("--csv", default="results/stopping.csv", help="per rule and surface")
    stopping.add_argument(
        "--trials-csv", default="results/stopping_trials.csv", help="per rule and trial"
    )
    stopping.add_argument("--figure", default="results/figures/stopping_lag_excess.png")
    stopping.set_defaults(func=cmd_stopping)
