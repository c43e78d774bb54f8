"""One database of several: the tables and views of results databases whose trials are
keyed alike, stacked, with the column ``implementation`` saying whose trial a row is.

gpal's run of a study and the authors' scripts' run of the same design
(target ``reference``) hold the same (surface, strategy, horizon, seed) keys, so they
cannot share one ``gpal build-db``; stacked here, every table and view of either is one
table of the combined file, which a user queries with the implementation as one more
key (``SELECT implementation, count(*) FROM trials GROUP BY 1``). ``horizon`` is text in
the combined file (each source has its own ENUM levels); ``trace_files``, a view that
reads a source's Parquet files where they lie, is left out (``traces`` holds the rows).
Written like the results database: a temporary file, checkpointed, reopened and its row
counts checked, then renamed over ``out``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import duckdb

from gpal.database.columns import describe
from gpal.database.read import DatabaseError
from gpal.database.write import STORAGE_VERSION, database_file
from gpal.traces.schema import GPAL, KEY_COLUMNS

#: Views that read files outside the database, not copied.
FILE_VIEWS = ("trace_files",)


def _relations(con: duckdb.DuckDBPyConnection, alias: str) -> dict[str, list[str]]:
    """Every table and view of the attached database ``alias``, with its columns."""
    rows = con.execute(
        "SELECT table_name, column_name FROM information_schema.columns "
        "WHERE table_catalog = ? ORDER BY table_name, ordinal_position",
        [alias],
    ).fetchall()
    out: dict[str, list[str]] = {}
    for table, column in rows:
        out.setdefault(table, []).append(column)
    return out


def _select(alias: str, table: str, columns: Sequence[str], implementation: str | None) -> str:
    """One source's rows of ``table``, horizon as text, with the implementation of each
    row's trial: from its ``trials`` row where the table is per trial, else the source's
    one implementation (``implementation``; None: the source's trials are of several, so
    a per-configuration table cannot be tagged) where it is per configuration."""

    def item(column: str) -> str:
        if column == "horizon":
            return 'CAST(r."horizon" AS VARCHAR) AS "horizon"'
        return f'r."{column}"'

    listed = ", ".join(item(c) for c in columns)
    source = f'{alias}."{table}" r'
    if "implementation" in columns or "strategy" not in columns:
        return f"SELECT {listed} FROM {source}"
    if set(KEY_COLUMNS) <= set(columns):
        keys = " AND ".join(f'r."{k}" = t."{k}"' for k in KEY_COLUMNS)
        return (
            f"SELECT {listed}, coalesce(t.implementation, '{GPAL}') AS implementation "
            f"FROM {source} LEFT JOIN {alias}.trials t ON {keys}"
        )
    if implementation is None:
        raise DatabaseError(
            f"combine-db: table {table} of a database holding several implementations "
            "cannot be told apart: combine the databases each run built"
        )
    return f"SELECT {listed}, '{implementation}' AS implementation FROM {source}"


def _implementation(
    con: duckdb.DuckDBPyConnection, alias: str, trial_columns: Sequence[str]
) -> str | None:
    """The one implementation of a source's trials (gpal for a database built before the
    column was added), None if they are of several."""
    if "implementation" not in trial_columns:
        return GPAL
    found = con.execute(f"SELECT DISTINCT coalesce(implementation, '{GPAL}') FROM {alias}.trials")
    values = [value for (value,) in found.fetchall()]
    return values[0] if len(values) == 1 else None


def combine_databases(databases: Sequence[Path], out: Path) -> dict[str, int]:
    """Stack the tables and views of ``databases`` into one file ``out``; return the rows
    per table written. Two sources holding the same trial of the same implementation
    are refused (one line): the combined keys must stay unique."""
    if len(databases) < 2:
        raise DatabaseError("combine-db: give at least two --database files to stack")
    aliases = [f"source{k}" for k in range(len(databases))]
    with database_file(out) as tmp:
        config = {"storage_compatibility_version": STORAGE_VERSION}
        with duckdb.connect(str(tmp), config=config) as con:
            selects: dict[str, list[str]] = {}
            keyed: dict[str, bool] = {}
            for alias, path in zip(aliases, databases, strict=True):
                if not Path(path).is_file():
                    raise DatabaseError(
                        f"combine-db: database {path} does not exist: build it first"
                    )
                con.execute(f"ATTACH '{Path(path).resolve().as_posix()}' AS {alias} (READ_ONLY)")
                relations = _relations(con, alias)
                if "trials" not in relations:
                    raise DatabaseError(
                        f"combine-db: {path} has no trials table: give results databases "
                        "(gpal build-db)"
                    )
                implementation = _implementation(con, alias, relations["trials"])
                for table, columns in relations.items():
                    if table not in FILE_VIEWS:
                        select = _select(alias, table, columns, implementation)
                        selects.setdefault(table, []).append(select)
                        keyed[table] = "strategy" in columns
            for table, parts in sorted(selects.items()):
                # per-trial rows are stacked; shared facts (surfaces, cells) kept once
                union = (" UNION ALL BY NAME " if keyed[table] else " UNION BY NAME ").join(parts)
                con.execute(f'CREATE TABLE main."{table}" AS {union}')
            keys = ", ".join(["implementation", *KEY_COLUMNS])
            (duplicates,) = con.execute(
                f"SELECT count(*) FROM (SELECT {keys} FROM main.trials "
                "GROUP BY ALL HAVING count(*) > 1)"
            ).fetchone()  # type: ignore[misc]
            if duplicates:
                raise DatabaseError(
                    f"combine-db: {duplicates} trials appear in more than one database under "
                    "the same implementation: combine databases of different runs"
                )
            for alias in aliases:
                con.execute(f"DETACH {alias}")
            describe(con)
            counts = _counts(con)
            con.execute("CHECKPOINT")
        with duckdb.connect(str(tmp), read_only=True) as con:
            written = _counts(con)
        if written != counts:
            raise DatabaseError(
                f"combine-db: {out} holds {written} rows per table, not {counts}; check the "
                "disk and rerun (the previous file is untouched)"
            )
    return counts


def _counts(con: duckdb.DuckDBPyConnection) -> dict[str, int]:
    """Rows per table of the open database's own catalog."""
    names = con.execute(
        "SELECT table_name FROM duckdb_tables() WHERE database_name = current_database()"
    ).fetchall()
    return {
        name: int(con.execute(f'SELECT count(*) FROM main."{name}"').fetchone()[0])  # type: ignore[index]
        for (name,) in sorted(names)
    }
