"""What every subcommand shares: the one-line parser, the one-line failure (exit
status :data:`EXIT_USAGE`) and the early check that an output can be written."""

from __future__ import annotations

import argparse
import sys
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
