"""`gpal query`: SQL against the results database, printed as a table or saved as a file.

The database is opened read-only, so a query can never change it (and never blocks the
pipeline's own readers), and a statement that would write elsewhere (``COPY ... TO``,
``EXPORT``, ``ATTACH``, ``INSTALL``, or a setting that writes a file, such as profiling
or log output) is refused before anything runs: a query writes nowhere. The result of
the last statement is printed as an aligned table, or written as CSV or Parquet; a
failure (a syntax error, an unknown table or column, a missing database, one written by
a newer DuckDB) is one line naming the problem and the fix, and no output file is written.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import TextIO

import duckdb
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
from tabulate import tabulate

from gpal.database.read import connect_read_only
from gpal.files import atomic_path

FORMATS = ("table", "csv", "parquet")


class QueryError(ValueError):
    """A query could not be run; the message says why and what to do."""


#: Statement types that write files or reach outside the database (a write to the database
#: itself is refused by DuckDB, which opened it read-only).
WRITING = frozenset(
    {
        duckdb.StatementType.COPY,
        duckdb.StatementType.COPY_DATABASE,
        duckdb.StatementType.EXPORT,
        duckdb.StatementType.ATTACH,
        duckdb.StatementType.DETACH,
        duckdb.StatementType.LOAD,
        duckdb.StatementType.EXTENSION,
    }
)
#: Words in an option's name that mark it as one that writes a file or loads code (e.g.
#: ``profiling_output``, ``log_query_path``, ``allow_unsigned_extensions``): a SET or
#: PRAGMA of such an option is refused; any other setting lasts only as long as the
#: query's own read-only connection.
WRITING_OPTION = re.compile(r"profil|log|output|path|directory|extension|external|secret", re.I)
#: The option a SET, RESET or PRAGMA statement names: its first word, after the scope
#: keyword (GLOBAL, SESSION or LOCAL) that a SET or RESET may put before it.
OPTION = re.compile(r"^\s*(?:SET|RESET|PRAGMA)\s+(?:(?:GLOBAL|SESSION|LOCAL)\s+)?(\w+)", re.I)


def writing_statement(text: str) -> str | None:
    """What the first statement of ``text`` that writes outside the database is (its
    statement type, with the option for a SET or PRAGMA), or None. A COPY that DuckDB
    parses as a PRAGMA (``COPY FROM DATABASE``) counts too. Text that does not parse
    returns None, so that DuckDB reports the syntax error itself."""
    try:
        statements = duckdb.extract_statements(text)
    except duckdb.Error:
        return None
    for statement in statements:
        if statement.type in WRITING or statement.query.lstrip().upper().startswith("COPY"):
            return statement.type.name
        option = OPTION.match(statement.query)
        if option and WRITING_OPTION.search(option.group(1)):
            return f"{statement.type.name} {option.group(1)}"
    return None


def run_query(database: Path, text: str) -> pa.Table | None:
    """The result of the last statement of ``text`` (None if it returns no rows at all)."""
    if not text.strip():
        raise QueryError('the query is empty: pass SQL, e.g. gpal query "SELECT * FROM summary"')
    writing = writing_statement(text)
    if writing is not None:
        raise QueryError(
            f"gpal query only reads, and this query holds a {writing} statement: save a "
            "result with --out FILE, or run DuckDB itself on a copy of the database"
        )
    with connect_read_only(Path(database)) as con:
        try:
            relation = con.sql(text)  # runs every statement; the last one's rows, if any
            return None if relation is None else relation.to_arrow_table()
        except duckdb.Error as err:
            raise QueryError(_explain(con, database, err)) from None


def _explain(con: duckdb.DuckDBPyConnection, database: Path, err: duckdb.Error) -> str:
    """One line: DuckDB's message (its lines joined) and the fix, with the tables to use."""
    message = " ".join(str(err).split())
    if isinstance(err, duckdb.InvalidInputException) and "read-only" in message:
        fix = "the results database is read-only: keep your own tables in a database of your own"
    else:
        names = [
            row[0]
            for row in con.execute(
                "SELECT DISTINCT table_name FROM duckdb_tables()"
                " UNION SELECT view_name FROM duckdb_views()"
                " WHERE NOT internal ORDER BY 1"
            ).fetchall()
        ]
        fix = f"fix the SQL; the tables of {database} are {', '.join(names)}"
    return f"query failed ({message}): {fix}"


def render_table(table: pa.Table) -> str:
    """An aligned text table with a header row and a line saying how many rows there are."""
    rows = [[_cell(v) for v in row.values()] for row in table.to_pylist()]
    body = tabulate(rows, headers=table.column_names, tablefmt="simple", disable_numparse=True)
    return f"{body}\n({table.num_rows} row{'s' if table.num_rows != 1 else ''})"


def _cell(value: object) -> str:
    if value is None:
        return "NULL"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def write_result(
    table: pa.Table | None, fmt: str, out: Path | None, stdout: TextIO = sys.stdout
) -> None:
    """Print ``table`` (format ``table`` or ``csv`` without ``out``) or write it to ``out``."""
    if fmt not in FORMATS:
        raise QueryError(f"unknown format {fmt!r}: use one of {', '.join(FORMATS)}")
    if fmt == "parquet" and out is None:
        raise QueryError("--format parquet writes a file: pass --out FILE.parquet")
    if table is None:
        table = pa.table({})
    if out is None:
        if fmt == "table":
            print(render_table(table), file=stdout)
        else:
            sink = pa.BufferOutputStream()
            pacsv.write_csv(_plain(table), sink)
            stdout.write(sink.getvalue().to_pybytes().decode())
        return
    with atomic_path(Path(out), suffix=f".tmp{Path(out).suffix}") as tmp:
        if fmt == "parquet":
            pq.write_table(table, tmp)
        elif fmt == "csv":
            pacsv.write_csv(_plain(table), tmp)
        else:
            tmp.write_text(render_table(table) + "\n")


def _plain(table: pa.Table) -> pa.Table:
    """``table`` with dictionary (ENUM) columns decoded, which the CSV writer needs."""
    columns = [
        col.cast(col.type.value_type) if pa.types.is_dictionary(col.type) else col
        for col in table.columns
    ]
    return pa.table(columns, names=table.column_names)
