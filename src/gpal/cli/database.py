"""The results database: `gpal build-db` writes it, `gpal query` reads it."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gpal.cli.common import (
    DEFAULT_DATABASE,
    Subcommands,
    check_writable,
    fail,
)


def cmd_build_db(args: argparse.Namespace) -> None:
    from gpal.database.build import build_database
    from gpal.database.export import export_summary
    from gpal.database.metrics import MIN_SETTLED
    from gpal.database.receipt import write_receipt

    check_writable(Path(args.out))
    if args.tables:
        check_writable(Path(args.tables) / "summary.csv")
    if args.receipt:
        check_writable(Path(args.receipt))
    expected = None
    if args.expect_settings:
        try:
            expected = json.loads(args.expect_settings)
        except json.JSONDecodeError as err:
            fail(f"--expect-settings is not valid JSON ({err.msg}): pass a JSON object")
        objects = isinstance(expected, dict) and all(
            isinstance(by_surface, dict) and all(isinstance(v, dict) for v in by_surface.values())
            for by_surface in expected.values()
        )
        if not objects:
            fail(
                "--expect-settings must map each strategy to an object of surface -> its "
                "settings object"
            )
    min_settled = MIN_SETTLED if args.min_settled is None else args.min_settled
    rows = build_database(args.traces, args.surfaces, Path(args.out), min_settled, expected)
    print(f"database: {len(args.traces)} trials -> {args.out}", file=sys.stderr)
    if args.tables:
        for path in export_summary(Path(args.out), Path(args.tables)):
            print(f"table: {path}", file=sys.stderr)
    if args.receipt:
        write_receipt(Path(args.receipt), Path(args.out), rows)
        print(f"receipt: {args.receipt}", file=sys.stderr)


def cmd_combine_db(args: argparse.Namespace) -> None:
    from gpal.database.combine import combine_databases

    check_writable(Path(args.out))
    counts = combine_databases([Path(d) for d in args.database], Path(args.out))
    print(
        f"database: {counts.get('trials', 0)} trials of {len(args.database)} databases "
        f"-> {args.out}",
        file=sys.stderr,
    )


def cmd_query(args: argparse.Namespace) -> None:
    """Run SQL (inline or from ``--file``) on the database; print or write the result.

    Printed to a pipe that closes early (``gpal query ... | head``), it ends quietly, as
    Unix tools do (SIGPIPE's default action), not with an error."""
    import signal

    from gpal.database.query import run_query, write_result

    signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    if (args.sql is None) == (args.file is None):
        fail('give the SQL inline (gpal query "SELECT ...") or with --file FILE, not both')
    if args.file is not None:
        try:
            text = Path(args.file).read_text(encoding="utf-8")
        except OSError as err:
            fail(f"cannot read SQL file {args.file} ({err.strerror}): pass an existing file")
        except UnicodeDecodeError as err:
            fail(
                f"SQL file {args.file} is not UTF-8 text (byte {err.start}): save it as UTF-8 "
                "(e.g. iconv -t UTF-8) or pass the SQL inline"
            )
    else:
        text = args.sql
    fmt = args.format or (
        "table" if args.out is None or not args.out.endswith(".parquet") else "parquet"
    )
    if fmt == "parquet" and not args.out:
        fail("--format parquet writes a file: pass --out FILE.parquet")
    if args.out:
        check_writable(Path(args.out))
    table = run_query(Path(args.database), text)
    write_result(table, fmt, Path(args.out) if args.out else None)
    if args.out:
        rows = table.num_rows if table is not None else 0
        print(f"query: {rows} rows -> {args.out}", file=sys.stderr)


def add_build_db(sub: Subcommands) -> None:
    """`gpal build-db`."""
    db = sub.add_parser("build-db", help="build the DuckDB results database from traces")
    db.add_argument("--traces", nargs="+", required=True, help="trace Parquet files")
    db.add_argument("--surfaces", nargs="+", required=True, help="gridded surface files")
    db.add_argument("--out", required=True, help="database file, e.g. results/gpal.duckdb")
    db.add_argument("--tables", help="also export summary CSV/Markdown into this folder")
    db.add_argument(
        "--receipt",
        help="once the database (and tables) are in place, write this JSON receipt of it "
        "(SHA-256, size, rows per table): what the pipeline's later rules depend on",
    )
    db.add_argument(
        "--min-settled",
        type=int,
        help="models inside the band (default: gpal.database.metrics.MIN_SETTLED)",
    )
    db.add_argument(
        "--expect-settings",
        help="JSON: strategy -> surface -> the trial settings the run asks for (as "
        "--settings-json of gpal trial, with fit.mode); a trace run otherwise is refused",
    )
    db.set_defaults(func=cmd_build_db)


def add_combine_db(sub: Subcommands) -> None:
    """`gpal combine-db`."""
    db = sub.add_parser(
        "combine-db",
        help="stack results databases of different implementations (gpal, the authors' "
        "scripts) into one, column implementation telling them apart",
    )
    db.add_argument(
        "--database", action="append", required=True, help="a results database (repeat)"
    )
    db.add_argument("--out", required=True, help="the combined database to write")
    db.set_defaults(func=cmd_combine_db)


def add_query(sub: Subcommands) -> None:
    """`gpal query`."""
    query = sub.add_parser(
        "query",
        help="run SQL on the results database; print a table, or write CSV/Parquet",
        epilog='e.g. gpal query "SELECT * FROM summary" or gpal query --file q.sql '
        "--format csv --out q.csv",
    )
    query.add_argument("sql", nargs="?", help="the SQL (or use --file)")
    query.add_argument("--file", help="file holding the SQL; the last statement's result is shown")
    query.add_argument("--database", default=DEFAULT_DATABASE, help=f"default {DEFAULT_DATABASE}")
    query.add_argument(
        "--format",
        choices=("table", "csv", "parquet"),
        help="table (aligned text, the default), csv, or parquet (needs --out)",
    )
    query.add_argument("--out", help="write the result to this file instead of printing it")
    query.set_defaults(func=cmd_query)
