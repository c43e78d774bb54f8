"""What every subcommand shares: the one-line parser, the one-line failure (exit
status :data:`EXIT_USAGE`), the one-line stop on SIGINT or SIGTERM and the early check
that an output can be written."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import NoReturn

EXIT_USAGE = 2
#: The default study's database: what every command reads unless told otherwise (the
#: default config's results_dir, workflow/config.yaml).
DEFAULT_DATABASE = "results/gpal.duckdb"

#: What ``add_subparsers`` returns: each topic module adds its subcommands to it.
Subcommands = argparse._SubParsersAction


class Parser(argparse.ArgumentParser):
    """argparse, but errors are one line (no usage dump) and name the allowed values."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see --help)\n")


def fail(message: str) -> NoReturn:
    print(f"gpal: error: {message}", file=sys.stderr)
    raise SystemExit(EXIT_USAGE)


#: The other fix of an unwritable output, for a command run by hand: in the pipeline the
#: rule names the output, so the fix a Snakemake user can apply comes first.
BY_HAND = "(or, running gpal by hand, choose another --out)"


class Interrupted(KeyboardInterrupt):
    """A stop signal arrived: unwinds the command as Ctrl-C does, so that every
    temporary file is removed on the way out."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise_interrupted(signum: int, frame: object) -> None:
    raise Interrupted(signum)


@contextmanager
def stops_on_signals(command: str) -> Iterator[None]:
    """Run ``gpal command`` so that SIGINT (Ctrl-C) or SIGTERM (``kill``, a cluster's
    time limit) ends it with one line on stderr and exit status 128 + the signal's number
    (130, 143), as a shell reports a process the signal stopped. SIGTERM would otherwise
    kill the process at once, leaving its temporary files behind."""
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_interrupted) if in_main else None
    try:
        yield
    except KeyboardInterrupt as stop:
        signum = stop.signum if isinstance(stop, Interrupted) else signal.SIGINT
        print(
            f"gpal: interrupted by {signal.Signals(signum).name}: `gpal {command}` stopped "
            "before it finished; no file is left half-written: rerun it",
            file=sys.stderr,
        )
        raise SystemExit(128 + signum) from None
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)


def check_writable(path: Path) -> None:
    """Refuse early (before any work) if the output folder cannot be created or written.

    Creates nothing that stays: the nearest existing ancestor folder must be a folder and
    must accept a file (a throw-away temporary file is made and removed), which also
    catches read-only file systems and /proc, where permission bits do not stop root.
    """
    import tempfile

    if path.is_dir():
        fail(f"output {path} is a folder: give --out a file name")
    parent = path.parent if str(path.parent) else Path(".")
    probe = parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        fail(
            f"output folder {parent} cannot be created: {probe} is a file: move {probe} "
            f"away and rerun {BY_HAND}"
        )
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as err:
        fail(
            f"output folder {parent} is not writable ({err.strerror}): make {probe} "
            f"writable and rerun {BY_HAND}"
        )


def check_figure(path: Path, option: str) -> None:
    """Refuse early a figure file whose suffix names no format gpal writes figures in
    (:data:`gpal.figures.formats.FIGURE_FORMATS`), then check that it can be written."""
    from gpal.figures.formats import format_problem

    problem = format_problem(path, option)
    if problem:
        fail(problem)
    check_writable(path)


def add_figure_format(parser: argparse.ArgumentParser, names: str) -> None:
    """``--figure-format``: the format of the figure files a command names itself."""
    from gpal.figures.formats import DEFAULT_FORMAT, FIGURE_FORMATS

    parser.add_argument(
        "--figure-format",
        choices=tuple(FIGURE_FORMATS),
        default=DEFAULT_FORMAT,
        help=f"format of {names} (default {DEFAULT_FORMAT}; the workflow passes figures.format)",
    )
