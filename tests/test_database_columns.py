"""Every column of the study database is described, from one source (gpal.database.columns),
inside the database and in the docs that list them."""

from __future__ import annotations

import re
from pathlib import Path

import duckdb
import pytest
from conftest import CHEAP_FIT, small_database
from workflow_runs import REPO

from gpal.database.columns import TABLES, column_lines
from gpal.trial.simulate import TrialConfig


@pytest.fixture(scope="module")
def database(tmp_path_factory: pytest.TempPathFactory, make_surface) -> Path:
    """A database of two short trials (a GP strategy and a science-blind path)."""
    configs = [
        TrialConfig("tiny", strategy, horizon, seed=0, n0=3, fit=CHEAP_FIT)
        for strategy, horizon in (("gpal", "1"), ("spiral", "1"))
    ]
    database, _ = small_database(tmp_path_factory.mktemp("columns"), make_surface(5), configs)
    return database


def test_every_table_view_and_column_of_the_database_is_described_in_it(database: Path) -> None:
    with duckdb.connect(str(database), read_only=True) as con:
        columns = con.execute(
            "SELECT table_name, column_name, data_type, comment FROM duckdb_columns() "
            "WHERE NOT internal"
        ).df()
        tables = con.execute(
            "SELECT table_name AS name, comment FROM duckdb_tables() UNION ALL "
            "SELECT view_name, comment FROM duckdb_views() WHERE NOT internal"
        ).df()
    undescribed = columns[columns.comment.isna() | (columns.comment == "")]
    assert undescribed.empty, undescribed[["table_name", "column_name"]].to_string()
    assert set(tables.name) == set(TABLES) and tables.comment.notna().all()
    assert not (columns.data_type == '"NULL"').any(), columns[columns.data_type == '"NULL"']
    metrics = columns[columns.table_name == "metrics"].set_index("column_name").comment
    assert metrics["samples_to_converge"].startswith("samples until the model settled")


def test_every_described_column_exists_so_no_description_outlives_its_column(
    database: Path,
) -> None:
    with duckdb.connect(str(database), read_only=True) as con:
        present = set(
            con.execute("SELECT table_name, column_name FROM duckdb_columns()").fetchall()
        )
    described = {(table, column) for table, (_, cols) in TABLES.items() for column in cols}
    assert described - present == set()


@pytest.mark.parametrize("doc", ["results/README.md", "docs/database.md"])
def test_the_docs_list_the_columns_as_described_in_code(doc: str) -> None:
    text = (REPO / doc).read_text()
    block = re.search(
        r"<!-- database-columns:start -->\n(.*?)<!-- database-columns:end -->", text, re.S
    )
    assert block, f"{doc} has no database-columns block"
    listed = [line.removeprefix("- ") for line in block.group(1).splitlines()]
    assert listed == column_lines(), (
        f"{doc}'s columns differ from gpal.database.columns.TABLES: rewrite the block with "
        f"gpal.studies.readme_blocks.replace_block(Path('{doc}'), 'database-columns', "
        "gpal.database.columns.column_lines())"
    )


def test_trace_files_reads_the_files_and_fails_on_a_missing_one(database: Path) -> None:
    """The view reads the trace files by the paths they had at build time (documented in
    docs/database.md); without them it fails, naming the file, while traces still answers."""
    moved = database.parent / "trace_0.parquet.moved"
    (database.parent / "trace_0.parquet").rename(moved)
    try:
        with duckdb.connect(str(database), read_only=True) as con:
            assert con.execute("SELECT count(*) FROM traces").fetchone()[0] > 0
            with pytest.raises(duckdb.IOException, match=r"trace_0\.parquet"):
                con.execute("SELECT count(*) FROM trace_files").fetchone()
    finally:
        moved.rename(database.parent / "trace_0.parquet")
