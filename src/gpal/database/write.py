"""Write the results database's tables into a DuckDB file that replaces ``out`` only once
it is known to be complete.

The file is written in DuckDB's storage format v1.0.0 (:data:`STORAGE_VERSION`), which
every DuckDB from 1.0.0 on reads, not only the one that wrote it. The ``horizon`` column
of every table is of the ENUM type :data:`gpal.strategies.horizons.HORIZON_TYPE`. Besides the tables
computed in Python, the file holds ``traces`` (every trace row, copied from the trace
files), the ``trace_files`` view (reading the trace files themselves, by absolute path)
and the tables and views of the packaged SQL files (``sql/trace_steps.sql``, the per-trial
running sums the later ones share, then ``sql/summary.sql``, ``sql/compat.sql`` and
``sql/followup.sql``, in that order).

The database is built in a temporary file, checkpointed, reopened and checked, and only
then renamed, so a failed build (a full disk included) leaves the previous database as it
was, and a reader of the previous one keeps reading it (the rename gives the name to the
new file; an open connection keeps the old one). One build writes a database at a time,
and it first removes the temporary files of a build killed before its cleanup
(:func:`gpal.files.sole_writer`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from importlib import resources
from pathlib import Path

import duckdb
import pandas as pd
import pyarrow as pa

from gpal.database.columns import describe
from gpal.database.read import DatabaseError, database_error
from gpal.files import commit, sole_writer, temporary_name, write_error
from gpal.strategies.horizons import HORIZON_TYPE, horizon_order
from gpal.traces.schema import TRACE_SCHEMA

#: DuckDB storage format the database is written in: readable by DuckDB 1.0.0 and later.
STORAGE_VERSION = "v1.0.0"


def sql(name: str) -> str:
    """The text of a packaged SQL file, e.g. ``sql("summary.sql")``."""
    return resources.files(__package__).joinpath("sql", name).read_text()


def write_verified(
    tables: dict[str, pd.DataFrame | None], traces: list[Path], out: Path
) -> dict[str, int]:
    """Write the tables to a new database beside ``out`` and rename it over ``out`` only
    once it is known to be complete; return the rows of each of its tables.

    DuckDB writes the tables to its write-ahead log and folds that into the file at a
    checkpoint; the checkpoint it makes on closing fails without an error (on a full disk
    it leaves a file without tables, and renaming the file would lose the log). So the
    checkpoint is explicit, the file is reopened read-only and every table's row count
    compared with what was written, and only then is it fsynced and renamed. Any failure
    is a :class:`DatabaseError` (one line) and ``out`` stays as it was.
    """
    files = ", ".join(f"'{p.resolve().as_posix()}'" for p in traces)
    # the paths hold key=value folders; their keys come from the files, not from the path;
    # files of older trace schema versions lack the newer columns (union_by_name)
    source = f"read_parquet([{files}], hive_partitioning = false, union_by_name = true)"
    with database_file(out) as tmp:
        with duckdb.connect(
            str(tmp), config={"storage_compatibility_version": STORAGE_VERSION}
        ) as con:
            horizons = con.execute(f"SELECT DISTINCT horizon FROM {source}").fetchall()
            levels = ", ".join(f"'{h}'" for h in horizon_order(h for (h,) in horizons))
            con.execute(f"CREATE TYPE {HORIZON_TYPE} AS ENUM ({levels})")
            for name, frame in tables.items():
                if frame is not None:
                    con.register("frame", frame)
                    con.execute(f"CREATE TABLE {name} AS SELECT {_columns(frame)} FROM frame")
                    con.unregister("frame")
            ordered = "surface, strategy, horizon, seed, step"
            columns = _trace_columns(con, source)
            con.execute(f"CREATE TABLE traces AS SELECT {columns} FROM {source} ORDER BY {ordered}")
            con.execute(f"CREATE VIEW trace_files AS SELECT {columns} FROM {source}")
            con.execute(sql("trace_steps.sql"))
            con.execute(sql("summary.sql"))
            con.execute(sql("compat.sql"))
            con.execute(sql("followup.sql"))
            describe(con)
            counts = _row_counts(con)
            con.execute("CHECKPOINT")
        with duckdb.connect(str(tmp), read_only=True) as con:
            written = _row_counts(con)
            has_view = con.execute(
                "SELECT count(*) FROM duckdb_views() WHERE view_name = 'trace_files'"
            ).fetchone()
        if written != counts or has_view != (1,):
            raise DatabaseError(
                f"database {out}: the written file holds {written} rows per table, not "
                f"{counts}; check the disk and rerun (the previous database is untouched)"
            )
    return written


@contextlib.contextmanager
def database_file(out: Path) -> Iterator[Path]:
    """The temporary DuckDB file a new ``out`` is written to: yielded for the caller to
    write, checkpoint and check; renamed over ``out`` when the block ends without an
    error, and removed, with its write-ahead log, whatever happens short of ``kill -9``
    (whose leftovers the next build removes: :func:`gpal.files.sole_writer`). A
    write-ahead log left after the caller's checkpoint (DuckDB's silent failure on a full
    disk), or any DuckDB or OS failure, is a one-line :class:`DatabaseError` and leaves
    ``out`` as it was."""
    with sole_writer(out, ".tmp"):
        tmp = temporary_name(out, ".tmp")
        tmp.unlink()  # DuckDB refuses an empty file; the unique name is what was wanted
        wal = tmp.with_name(f"{tmp.name}.wal")
        try:
            yield tmp
            if wal.exists():
                raise DatabaseError(
                    f"database {out}: DuckDB left its write-ahead log after the checkpoint; "
                    "check the disk and rerun"
                )
            commit(tmp, out)
        except duckdb.Error as err:
            raise database_error(out, err) from None
        except OSError as err:
            raise write_error(out, err) from None
        finally:
            tmp.unlink(missing_ok=True)
            wal.unlink(missing_ok=True)


_ENUM_HORIZON = f"CAST(horizon AS {HORIZON_TYPE}) AS horizon"
#: DuckDB types of the trace columns a schema version added (absent from older files).
_DUCKDB_TYPES = {pa.float64(): "DOUBLE", pa.string(): "VARCHAR"}


def _trace_columns(con: duckdb.DuckDBPyConnection, source: str) -> str:
    """The select list that reads trace files as the current trace schema, in its order:
    a column no file holds (every file predates it) is NULL, ``horizon`` the ENUM."""
    present = {row[0] for row in con.execute(f"DESCRIBE SELECT * FROM {source}").fetchall()}
    items = []
    for field in TRACE_SCHEMA:
        if field.name == "horizon":
            items.append(_ENUM_HORIZON)
        elif field.name in present:
            items.append(field.name)
        else:
            items.append(f"CAST(NULL AS {_DUCKDB_TYPES[field.type]}) AS {field.name}")
    return ", ".join(items)


def _columns(frame: pd.DataFrame) -> str:
    """The select list that copies ``frame``, its ``horizon`` column cast to the ENUM."""
    return f"* REPLACE ({_ENUM_HORIZON})" if "horizon" in frame.columns else "*"


def _row_counts(con: duckdb.DuckDBPyConnection) -> dict[str, int]:
    """Rows per base table of the open database."""
    names = [row[0] for row in con.execute("SELECT table_name FROM duckdb_tables()").fetchall()]
    return {
        name: int(con.execute(f'SELECT count(*) FROM "{name}"').fetchone()[0])  # type: ignore[index]
        for name in sorted(names)
    }
