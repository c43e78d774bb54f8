"""Problems outside gpal's own files are one line too, naming the file and the fix.

- The results database (read by `gpal plot`, `gpal report`, `gpal query`): missing,
  not a DuckDB file, or locked by another process
  (which process, and what to do).
- Strategy plugin files: a syntax error, a name registered twice, a missing module.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import duckdb
import pytest
from workflow_runs import gpal_in_process


def _one_line(result: subprocess.CompletedProcess[str]) -> str:
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("gpal: error: ")
    return lines[0]


def _readers(database: Path, tmp_path: Path) -> dict[str, list[str]]:
    """Every command that opens the database, with its arguments."""
    return {
        "plot": ["plot", "surfaces", "--database", str(database), "--out", str(tmp_path / "a.png")],
        "report": [
            "report", "--database", str(database), "--out", str(tmp_path / "r.md"),
            "--csv", str(tmp_path / "r.csv"), "--headline", str(tmp_path / "h.txt"),
        ],
        "query": ["query", "--database", str(database), "--out", str(tmp_path / "q.csv"),
                  "SELECT 1"],
    }  # fmt: skip


@pytest.mark.parametrize("command", ["plot", "report", "query"])
def test_a_missing_database_is_one_line(command: str, tmp_path: Path) -> None:
    database = tmp_path / "results" / "gpal.duckdb"
    line = _one_line(gpal_in_process(*_readers(database, tmp_path)[command], cwd=tmp_path))
    assert f"database {database} does not exist" in line and "snakemake -j2" in line
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("command", ["plot", "report", "query"])
def test_a_file_that_is_not_a_database_is_one_line(command: str, tmp_path: Path) -> None:
    database = tmp_path / "gpal.duckdb"
    database.write_bytes(b"PAR1 a parquet file, say, under the database's name")
    line = _one_line(gpal_in_process(*_readers(database, tmp_path)[command], cwd=tmp_path))
    assert f"{database} is not a DuckDB database" in line and "rebuild" in line


def test_a_locked_database_names_the_holder(tmp_path: Path) -> None:
    database = tmp_path / "gpal.duckdb"
    with duckdb.connect(str(database)) as con:
        con.execute("CREATE TABLE surface_cells AS SELECT 1 AS cell")
    holder = subprocess.Popen(
        [
            sys.executable, "-c",
            "import duckdb, sys, time\n"
            f"con = duckdb.connect({str(database)!r})\n"
            "print('holding', flush=True)\n"
            "time.sleep(120)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "holding"
        line = _one_line(gpal_in_process(*_readers(database, tmp_path)["plot"], cwd=tmp_path))
    finally:
        holder.kill()
        holder.wait()
    assert f"database {database} is locked by another process" in line
    assert f"PID {holder.pid}" in line and "close that connection" in line


PLUGINS = {
    "syntax error": ("def broken(:\n", "has a syntax error (line 1"),
    "duplicate name": (
        "from gpal.strategies import SciencePolicy, register\n\n\n"
        '@register("spiral", horizons=("2",))\n'
        "class Again(SciencePolicy):\n    pass\n",
        "strategy 'spiral' is registered twice",
    ),
    "missing module": ("import gpal_no_such_module\n", "imports module 'gpal_no_such_module'"),
}


@pytest.mark.parametrize("case", sorted(PLUGINS))
def test_a_bad_plugin_file_is_one_line_naming_it(case: str, tmp_path: Path) -> None:
    text, needle = PLUGINS[case]
    plugin = tmp_path / "my_strategy.py"
    plugin.write_text(text)
    out = tmp_path / "trace.parquet"
    result = gpal_in_process(
        "trial", "--plugin", str(plugin), "--surface", "parabola", "--strategy", "spiral",
        "--horizon", "2", "--seed", "0", "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    line = _one_line(result)
    assert f"plugin file {plugin}" in line and needle in line, line
    assert not out.exists()


def _bench_cases(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    """Bad inputs of the `gpal bench` subcommands, with what the message must name."""
    bad_record = tmp_path / "grid_seconds.txt"
    bad_record.write_text("about ten minutes\n")
    out = ["--out-dir", str(tmp_path / "out")]
    return {
        "missing grid record": (
            ["bench", "speed", "--grid-seconds", str(tmp_path / "none.txt"), *out],
            "none.txt does not exist",
        ),
        "traces folder missing": (
            ["bench", "compare-fit-modes", "--traces-dir", str(tmp_path / "none"), *out],
            "is not a folder",
        ),
        "trace file missing": (
            ["bench", "compare-fit-modes", "--traces", str(tmp_path / "t.parquet"), *out],
            "input(s) missing",
        ),
        "animation database missing": (
            [
                "bench",
                "animation",
                "--database",
                str(tmp_path / "none.duckdb"),
                "--surface",
                "tiny",
                "--out",
                str(tmp_path / "out" / "animation.md"),
            ],
            "none.duckdb does not exist",
        ),
        "no trace source": (["bench", "compare-fit-modes", *out], "--traces-dir"),
        "unknown benchmark": (["bench", "warp"], "invalid choice"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "missing grid record",
        "traces folder missing",
        "trace file missing",
        "animation database missing",
    ],
)
def test_a_bad_benchmark_input_is_one_line(case: str, tmp_path: Path) -> None:
    args, named = _bench_cases(tmp_path)[case]
    assert named in _one_line(gpal_in_process(*args, cwd=tmp_path))
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("case", ["no trace source", "unknown benchmark"])
def test_a_bad_benchmark_argument_is_one_line(case: str, tmp_path: Path) -> None:
    args, named = _bench_cases(tmp_path)[case]
    result = gpal_in_process(*args, cwd=tmp_path)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert named in result.stderr and "(see --help)" in result.stderr


def test_a_grid_record_without_seconds_is_refused_with_the_fix(tmp_path: Path) -> None:
    from gpal.benchmarks.speed_analysis import SpeedBenchError, read_grid_seconds

    record = tmp_path / "grid_seconds.txt"
    record.write_text("about ten minutes\n")
    with pytest.raises(SpeedBenchError, match="neither JSON nor a number"):
        read_grid_seconds(record)
    record.write_text('{"fit_mode": "fast"}')
    with pytest.raises(SpeedBenchError, match="no numeric 'seconds'"):
        read_grid_seconds(record)
