"""The README's recovery recipes work as written.

- The commands after a hard kill repeat the run's own ``--configfile`` (without it
  Snakemake would plan the default grid over a tiny run's folder).
- The recipe for keeping one's own tables (a database of one's own that ATTACHes
  ours) runs, and the user's table survives a rebuild of ``results/gpal.duckdb``.
"""

from __future__ import annotations

import re
from pathlib import Path

import duckdb
from workflow_runs import REPO

from gpal.database.build import build_database

#: The README and the troubleshooting page it links to, where the recipes are written.
DOCS = (REPO / "README.md").read_text() + (REPO / "docs" / "troubleshooting.md").read_text()


def _block_after(marker: str) -> str:
    """The first fenced code block after ``marker`` in the README or its troubleshooting page."""
    assert marker in DOCS, marker
    found = re.search(r"```[a-z]*\n(.*?)```", DOCS.split(marker, 1)[1], re.S)
    assert found, marker
    return found.group(1)


def test_recovery_commands_keep_the_runs_configfile() -> None:
    block = _block_after("**An interrupted run**")
    commands = [part.strip() for part in block.replace("\n", " && ").split("&&") if part.strip()]
    assert any("--rerun-incomplete" in c for c in commands)
    assert any("--unlock" in c for c in commands)
    for command in commands:
        assert command.startswith("snakemake") and "--configfile" in command, command


def test_own_tables_in_a_database_that_attaches_ours(good_trace: Path, monkeypatch) -> None:
    root = good_trace.parent.parent
    monkeypatch.chdir(root)
    surfaces = [root / "surfaces" / "tiny.parquet"]
    ours = Path("results/gpal.duckdb")
    build_database([good_trace], surfaces, ours)
    recipe = _block_after("**The database is derived.**")
    assert "ATTACH 'results/gpal.duckdb'" in recipe and "READ_ONLY" in recipe
    with duckdb.connect("mine.duckdb") as con:
        con.execute(
            recipe.replace("WHERE found_minimum", "WHERE true")
        )  # the tiny trial may miss it
    build_database([good_trace], surfaces, ours)  # the next pipeline run rebuilds ours
    with duckdb.connect("mine.duckdb", read_only=True) as con:
        assert con.execute("SELECT count(*) FROM my_picks").fetchone() == (1,)
