"""Open the results database for reading, and say in one line why a DuckDB failure on it
happened and what to do (a missing, foreign, locked, newer-format or full-disk file)."""

from __future__ import annotations

import re
from pathlib import Path

import duckdb


class DatabaseError(ValueError):
    """The results database cannot be written or opened; the message says what to do."""


def database_error(path: Path, err: Exception) -> DatabaseError:
    """One line for a DuckDB failure on ``path``: which problem, and what to do."""
    message = " ".join(str(err).split())
    if "No space left" in message or "Disk full" in message.lower():
        return DatabaseError(
            f"cannot write database {path} (no space left on device): free space on the "
            f"file system of {path.parent} and rerun; the previous database is untouched"
        )
    if "Could not set lock" in message:
        holder = re.search(r"held in (.*?) \(PID (\d+)\)", message)
        who = f"{holder.group(1)}, PID {holder.group(2)}" if holder else "another process"
        return DatabaseError(
            f"database {path} is locked by another process ({who}): close that connection "
            "(or open the database with read_only=True there) and rerun"
        )
    if "newer version of DuckDB" in message:
        found = re.search(r"version number (\d+).*?between (\d+) and (\d+)", message)
        which = (
            f" (storage version {found.group(1)}; this one reads {found.group(2)}-{found.group(3)})"
            if found
            else ""
        )
        return DatabaseError(
            f"database {path} was written by a newer DuckDB than this one ({duckdb.__version__})"
            f"{which}: rebuild it with `snakemake -j2` (it is derived from the traces), or "
            "open it with a DuckDB at least as new as the one that wrote it"
        )
    if "not a valid DuckDB database" in message:
        return DatabaseError(
            f"{path} is not a DuckDB database (or is damaged): delete it and rebuild it with "
            "`snakemake -j2` (it is derived from the traces)"
        )
    return DatabaseError(f"database {path}: {message}: rebuild it with `snakemake -j2`")


def connect_read_only(path: Path) -> duckdb.DuckDBPyConnection:
    """Open the results database for reading; a missing, foreign or locked file is a
    one-line :class:`DatabaseError` saying which and what to do."""
    path = Path(path)
    if not path.is_file():
        raise DatabaseError(
            f"database {path} does not exist: build it with `snakemake -j2` "
            "(or `gpal build-db`), or pass the path of an existing one"
        )
    try:
        return duckdb.connect(str(path), read_only=True)
    except duckdb.Error as err:
        raise database_error(path, err) from None
