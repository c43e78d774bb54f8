"""The results database stands alone, and `gpal query` reads it from anywhere.

- Every table, the traces included, is in the file: a copy opens from another directory
  after the trace files are gone; the ``trace_files`` view reads the Parquet files.
- Horizons sort as numbers (2 before 10, ``global`` last) in every table.
- `gpal query` prints an aligned table, writes CSV or Parquet, and every failure (a
  syntax error, an unknown table, a database from a newer DuckDB) is one line with no
  output file.
"""

from __future__ import annotations

import shutil
import struct
from pathlib import Path

import duckdb
import pyarrow.parquet as pq
import pytest
from conftest import CHEAP_FIT
from workflow_runs import run_gpal

from gpal.database.build import build_database
from gpal.strategies.horizons import HORIZON_TYPE, horizon_order
from gpal.traces.storage import write_surface, write_trace
from gpal.trial.simulate import TrialConfig, run_trial


@pytest.fixture(scope="module")
def database(tmp_path_factory: pytest.TempPathFactory, make_surface) -> Path:
    """A database of two short gpal_jump trials, horizons 2 and 10 (text order would swap
    them; gpal_jump declares both)."""
    root = tmp_path_factory.mktemp("db")
    surface = make_surface(5)
    surface_file = root / "surfaces" / "tiny.parquet"
    write_surface(surface, surface_file)
    traces = []
    for horizon in ("10", "2"):
        config = TrialConfig("tiny", "gpal_jump", horizon, seed=1, n0=3, fit=CHEAP_FIT)
        trace = run_trial(surface, config)
        path = root / "traces" / f"horizon={horizon}.parquet"
        meta = {**config.as_dict(), "surface_info": surface.describe()}
        write_trace(trace, path, meta, trace.attrs.get("final_posterior"))
        traces.append(path)
    build_database(traces, [surface_file], root / "gpal.duckdb")
    return root / "gpal.duckdb"


def _one_line(result) -> str:
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gpal: error: "), result.stderr
    return lines[0]


def test_horizon_order_is_numeric_with_global_last() -> None:
    assert horizon_order(["global", "10", "2", "1", "5", "2"]) == ["1", "2", "5", "10", "global"]


def test_every_table_sorts_horizons_as_numbers(database: Path) -> None:
    with duckdb.connect(str(database), read_only=True) as con:
        for table in ("traces", "trace_files", "trials", "metrics", "summary", "compat_metrics"):
            got = con.execute(f"SELECT DISTINCT horizon FROM {table} ORDER BY horizon").fetchall()
            assert got == [("2",), ("10",)], table
            kind = con.execute(f"SELECT typeof(horizon) FROM {table} LIMIT 1").fetchone()
            assert kind is not None and kind[0].startswith("ENUM"), (table, kind)
        assert con.execute("SELECT count(*) FROM metrics WHERE horizon = '2'").fetchone() == (1,)
    assert HORIZON_TYPE == "horizon_enum"


def test_a_copy_opens_elsewhere_without_the_trace_files(database: Path, tmp_path: Path) -> None:
    copy = tmp_path / "shared" / "copy.duckdb"
    copy.parent.mkdir()
    shutil.copy2(database, copy)
    gone = tmp_path / "gone"
    shutil.copytree(database.parent / "traces", gone)
    shutil.rmtree(database.parent / "traces")
    try:
        elsewhere = tmp_path / "elsewhere"
        elsewhere.mkdir()
        result = run_gpal("query", "--database", str(copy), "SELECT count(*) AS n FROM traces",
                          cwd=elsewhere)  # fmt: skip
        with duckdb.connect(str(copy), read_only=True) as con:
            rows = con.execute("SELECT count(*) FROM metrics").fetchone()
            samples = con.execute("SELECT sum(samples_total) FROM metrics").fetchone()
    finally:
        shutil.copytree(gone, database.parent / "traces")
    assert result.returncode == 0, result.stderr
    assert rows == (2,)
    lines = result.stdout.splitlines()
    assert lines[0].strip() == "n" and lines[2].strip() == str(samples[0])  # type: ignore[index]
    assert lines[-1] == "(1 row)"


def test_the_trace_files_view_reads_the_parquet_files(database: Path, tmp_path: Path) -> None:
    with duckdb.connect(str(database), read_only=True) as con:
        table = con.execute("SELECT * FROM traces ORDER BY horizon, step").df()
        view = con.execute("SELECT * FROM trace_files ORDER BY horizon, step").df()
    assert len(table) == len(view) > 0
    assert table.astype(str).equals(view.astype(str))


def test_query_prints_an_aligned_table(database: Path, tmp_path: Path) -> None:
    result = run_gpal(
        "query", "--database", str(database),
        "SELECT horizon, trials FROM summary ORDER BY horizon", cwd=tmp_path,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].split() == ["horizon", "trials"]
    assert set(lines[1]) <= {"-", " "}
    assert [line.split() for line in lines[2:4]] == [["2", "1"], ["10", "1"]]
    assert lines[0].index("trials") == lines[2].index("1", 7)  # columns aligned
    assert lines[-1] == "(2 rows)"


def test_query_from_a_file_to_csv_and_parquet(database: Path, tmp_path: Path) -> None:
    sql = tmp_path / "q.sql"
    sql.write_text("SET threads = 1;\nSELECT horizon, seed FROM trials ORDER BY horizon;\n")
    csv, parquet = tmp_path / "q.csv", tmp_path / "q.parquet"
    args = ["query", "--database", str(database), "--file", str(sql)]
    assert run_gpal(*args, "--format", "csv", "--out", str(csv), cwd=tmp_path).returncode == 0
    assert csv.read_text().splitlines() == ['"horizon","seed"', '"2",1', '"10",1']
    assert run_gpal(*args, "--out", str(parquet), cwd=tmp_path).returncode == 0
    assert pq.read_table(parquet).column("horizon").to_pylist() == ["2", "10"]


def test_a_sql_file_that_is_not_utf8_is_one_line_with_the_fix(
    database: Path, tmp_path: Path
) -> None:
    sql = tmp_path / "latin1.sql"
    sql.write_bytes("SELECT 'Mondkrater Schöne' AS name;\n".encode("latin-1"))
    result = run_gpal("query", "--database", str(database), "--file", str(sql), cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"gpal: error: SQL file {sql} is not UTF-8 text (byte 22): save it as UTF-8 "
        "(e.g. iconv -t UTF-8) or pass the SQL inline"
    ]


@pytest.mark.parametrize(
    ("sql", "expected"),
    [
        ("SELEC horizon FROM trials", "syntax error"),
        ("SELECT * FROM tracez", "Table with name tracez does not exist"),
        ("CREATE TABLE mine AS SELECT 1", "read-only"),
    ],
)
def test_a_failing_query_is_one_line_and_writes_nothing(
    database: Path, tmp_path: Path, sql: str, expected: str
) -> None:
    out = tmp_path / "q.csv"
    line = _one_line(run_gpal("query", "--database", str(database), "--out", str(out), sql,
                              cwd=tmp_path))  # fmt: skip
    assert expected in line and "query failed" in line
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "sql",
    [
        "COPY trials TO '{out}'",
        "SELECT 1; COPY (SELECT * FROM trials) TO '{out}' (FORMAT parquet)",
        "EXPORT DATABASE '{out}'",
        "ATTACH '{out}' AS other",
        "SET profiling_output = '{out}'",
        "PRAGMA enable_profiling = 'json'",
    ],
)
def test_a_query_that_would_write_is_refused_and_writes_nothing(
    database: Path, tmp_path: Path, sql: str
) -> None:
    target = tmp_path / "written"
    line = _one_line(
        run_gpal("query", "--database", str(database), sql.format(out=target), cwd=tmp_path)
    )
    assert "gpal query only reads" in line
    assert list(tmp_path.iterdir()) == []


def test_a_pipe_closed_early_ends_the_query_quietly(database: Path, tmp_path: Path) -> None:
    import subprocess
    import sys

    sql = "SELECT * FROM range(200000)"
    command = (
        f"{sys.executable} -m gpal.cli query --database {database} --format csv '{sql}' | head -n 2"
    )
    result = subprocess.run(
        ["bash", "-o", "pipefail", "-c", command], capture_output=True, text=True, cwd=tmp_path
    )
    assert result.stdout.splitlines()[0].strip('"') == "range"
    assert result.stderr == ""  # no "cannot read or write" line, no traceback


def _as_if_from_a_newer_duckdb(database: Path, out: Path) -> None:
    """Copy ``database`` with a storage version no DuckDB of today reads, and the header's
    checksum recomputed as DuckDB computes it (xor of each 8-byte word times a constant)."""
    header = bytearray(database.read_bytes())
    header[12:20] = struct.pack("<Q", 5000)
    checksum = 5381
    for (word,) in struct.iter_unpack("<Q", bytes(header[8:4096])):
        checksum ^= (word * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    header[:8] = struct.pack("<Q", checksum)
    out.write_bytes(bytes(header))


def test_a_database_from_a_newer_duckdb_is_one_line(database: Path, tmp_path: Path) -> None:
    newer = tmp_path / "newer.duckdb"
    _as_if_from_a_newer_duckdb(database, newer)
    line = _one_line(run_gpal("query", "--database", str(newer), "SELECT 1", cwd=tmp_path))
    assert f"database {newer} was written by a newer DuckDB" in line
    assert "storage version 5000" in line and "snakemake -j2" in line


def _duckdb_cli() -> list[str] | None:
    """The ``duckdb`` command-line client to test: GPAL_DUCKDB_CLI (a path), else one on
    the PATH; None if there is neither (it is not a dependency of gpal)."""
    import os

    path = os.environ.get("GPAL_DUCKDB_CLI") or shutil.which("duckdb")
    return [path] if path else None


@pytest.mark.skipif(_duckdb_cli() is None, reason="no duckdb command-line client to test")
def test_the_duckdb_command_line_client_reads_the_database_read_only(database: Path) -> None:
    """What the README promises of the ``duckdb`` client (``pip install duckdb-cli``): it
    opens gpal's database read-only and gets the same rows as the Python package."""
    import subprocess

    cli = _duckdb_cli()
    assert cli is not None
    sql = "SELECT horizon, count(*) AS n FROM metrics GROUP BY 1 ORDER BY 1"
    out = subprocess.run(
        [*cli, "-readonly", "-csv", str(database), "-c", sql],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    with duckdb.connect(str(database), read_only=True) as con:
        rows = con.execute(sql).fetchall()
    assert out.stdout.split() == ["horizon,n", *[f"{h},{n}" for h, n in rows]]
