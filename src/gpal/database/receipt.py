"""The receipt of a built results database: a small JSON file saying which database file
a build put in place (its SHA-256 and size) and what it holds (rows per table).

The pipeline declares the receipt, not the database, as the output of its build rule:
Snakemake deletes a job's outputs before the job runs and after it fails, which would
leave no database to read during a rebuild, or after a refused or killed one. `gpal
build-db` replaces the database only once the new one is verified, so the previous one
stays readable until then, and writes the receipt last. A receipt that no longer
describes its database (the file was deleted or changed since) is stale
(:func:`receipt_problem`): the pipeline removes it, and the database is rebuilt.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import duckdb

from gpal.data.raw import sha256_of
from gpal.database.write import STORAGE_VERSION
from gpal.files import write_text


def write_receipt(receipt: Path, database: Path, rows: Mapping[str, int]) -> None:
    """Write (atomically) the receipt of the database file ``database`` as it is now,
    which holds ``rows`` rows per table."""
    database = Path(database)
    record = {
        "database": str(database),
        "sha256": sha256_of(database),
        "bytes": database.stat().st_size,
        "rows": dict(sorted(rows.items())),
        "storage_version": STORAGE_VERSION,
        "duckdb_version": duckdb.__version__,
    }
    write_text(Path(receipt), json.dumps(record, indent=2) + "\n")


def receipt_problem(receipt: Path, database: Path) -> str | None:
    """Why ``receipt`` does not describe the file ``database`` as it is now: it is
    missing, or its size or SHA-256 differs from the receipt's, or the receipt is no
    receipt. None if it does, or if there is no receipt (nothing claims a database)."""
    receipt, database = Path(receipt), Path(database)
    if not receipt.is_file():
        return None
    try:
        record = json.loads(receipt.read_text())
        size, sha256 = int(record["bytes"]), str(record["sha256"])
    except (OSError, ValueError, TypeError, KeyError):
        return f"{receipt} is not a database receipt"
    if not database.is_file():
        return f"{database} is missing"
    if database.stat().st_size != size or sha256_of(database) != sha256:
        return f"{database} differs from the database its build wrote ({receipt})"
    return None
