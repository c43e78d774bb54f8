"""What every subcommand shares: the one-line parser, the one-line failure (exit
status :data:`EXIT_USAGE`), the early check that an output can be written and the
clean stop on SIGTERM or SIGINT."""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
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
        fail(f"output folder {parent} cannot be created: {probe} is a file: choose another --out")
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as err:
        fail(f"output folder {parent} is not writable ({err.strerror}): choose another --out")


class StoppedError(ValueError):
    """The command was stopped by a signal before it finished (:func:`stopping_cleanly`)."""


@contextlib.contextmanager
def stopping_cleanly(kept: str) -> Iterator[None]:
    """Inside the block, SIGTERM and SIGINT raise :class:`StoppedError` (one line, with
    ``kept``: what the command leaves in place), so that every ``finally`` on the way out
    runs and the command's temporary files are removed: the default action of SIGTERM
    (what Snakemake, Slurm and ``kill`` send) ends the process at once, leaving them
    behind. The previous handlers are restored when the block ends."""

    def stop(signum: int, frame: FrameType | None) -> NoReturn:
        name = signal.Signals(signum).name
        raise StoppedError(f"stopped by {name} before it finished ({kept}): rerun it")

    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
