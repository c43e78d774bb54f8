"""`gpal` command line: the subcommands the Snakemake rules (and users) call.

Only this package touches argv, paths and exit codes. Every known failure is a
one-line message on stderr naming the problem and the fix, with exit status 2
(:data:`EXIT_USAGE`), and nothing is written; SIGINT or SIGTERM stops a command with
one line too (:func:`~gpal.cli.common.stops_on_signals`). Each topic module adds its
subcommands (:mod:`.trial`, :mod:`.data`, :mod:`.database`, :mod:`.reports`,
:mod:`.bench`, :mod:`.reference`); :func:`build_parser` lists them in the order
``gpal --help`` shows.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from gpal.cli import bench, data, database, reference, reports, trial
from gpal.cli.common import EXIT_USAGE, Parser, fail, stops_on_signals
from gpal.cli.plugins import load_plugins

__all__ = ["EXIT_USAGE", "build_parser", "load_plugins", "main"]

#: Each subcommand's parser, in the order of ``gpal --help``.
SUBCOMMANDS = (
    trial.add_trial,
    trial.add_grid_surface,
    data.add_obtain_raw,
    data.add_derive_dem,
    database.add_build_db,
    database.add_combine_db,
    reports.add_plot,
    reports.add_animate,
    reports.add_report,
    reports.add_followup,
    reports.add_stopping,
    database.add_query,
    bench.add_bench,
    data.add_check_traces,
    reference.add_reference_trial,
    reference.add_reference_read,
    reference.add_reference_dem,
)


def build_parser() -> Parser:
    from gpal import __version__

    parser = Parser(prog="gpal", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"gpal {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for add in SUBCOMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    load_plugins(argv)
    # argparse mishandles "--" inside a subcommand: what follows it is passed on verbatim
    cut = argv.index("--") if "--" in argv else len(argv)
    args, passed_on = build_parser().parse_args(argv[:cut]), argv[cut + 1 :]
    if cut < len(argv) and not hasattr(args, "passed_on"):
        fail(f"`gpal {args.command}` takes no arguments after --")
    args.passed_on = passed_on
    try:
        with stops_on_signals(args.command):
            args.func(args)
    except ValueError as err:  # every gpal error class is a ValueError with a one-line fix
        fail(str(err).splitlines()[0])
    except OSError as err:  # e.g. a full disk met outside gpal's own writers
        where = f" {err.filename}" if err.filename else ""
        reason = err.strerror or str(err).splitlines()[0]
        fail(f"cannot read or write{where} ({reason}): free space or fix permissions and rerun")
