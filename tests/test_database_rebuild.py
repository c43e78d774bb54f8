"""The last good database stays readable until a new one is verified (issue "trust",
hostile case 5).

- `gpal build-db` stopped by SIGTERM or SIGINT leaves the previous database byte for
  byte and no temporary file; one killed by SIGKILL leaves its temporary files, and the
  next build removes them. One build writes a database at a time.
- Its receipt (`--receipt`) says which file the build put in place; a database deleted
  or changed since no longer matches it.
- In the pipeline, where the receipt, not the database, is the build rule's output: a
  refused build leaves the database as it was, the database answers queries all through
  a rebuild, the rebuild removes a killed build's leftovers, and a database deleted by
  hand is rebuilt.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import duckdb
import pyarrow.parquet as pq
import pytest
from workflow_runs import (
    TINY,
    TINY_RESULTS,
    gpal_in_process,
    snakemake,
    snakemake_env,
    trace_digest,
)

from gpal.database.receipt import receipt_problem
from gpal.files import sole_writer, temporary_name

#: `gpal build-db` whose build sends itself signal SIG once the new database's tables
#: are written (the temporary file exists, the old database is still in place).
SIGNALLED_BUILD = """
import os, signal, sys
import gpal.database.write as write
from gpal.cli import main

described = write.describe

def describe(con):
    described(con)
    os.kill(os.getpid(), signal.{sig})
    signal.pause()  # the handler (or the kernel) ends the build here

write.describe = describe
main(sys.argv[1:])
"""


def _build_args(good_trace: Path, out: Path) -> list[str]:
    root = good_trace.parent.parent
    surfaces = str(root / "surfaces" / "tiny.parquet")
    return ["build-db", "--traces", str(good_trace), "--surfaces", surfaces, "--out", str(out)]


@pytest.fixture
def database(good_trace: Path) -> Path:
    """``results/gpal.duckdb`` built from the good trace: the last good database."""
    out = good_trace.parent.parent / "results" / "gpal.duckdb"
    result = gpal_in_process(*_build_args(good_trace, out), cwd=out.parent.parent)
    assert result.returncode == 0, result.stderr
    return out


def _signalled_build(good_trace: Path, out: Path, sig: str) -> subprocess.CompletedProcess[str]:
    script = SIGNALLED_BUILD.format(sig=sig)
    return subprocess.run(
        [sys.executable, "-c", script, *_build_args(good_trace, out)],
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_stopped_build_keeps_the_database_and_leaves_no_temporary_file(
    good_trace: Path, database: Path, sig: str
) -> None:
    before = database.read_bytes()
    result = _signalled_build(good_trace, database, sig)
    assert result.returncode == 128 + signal.Signals[sig], (result.returncode, result.stderr)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and f"interrupted by {sig}" in lines[0], lines
    assert database.read_bytes() == before
    assert sorted(p.name for p in database.parent.iterdir()) == ["gpal.duckdb"]


def test_the_next_build_removes_what_a_killed_build_left(good_trace: Path, database: Path) -> None:
    before = database.read_bytes()
    killed = _signalled_build(good_trace, database, "SIGKILL")
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    left = sorted(p.name for p in database.parent.iterdir() if p.name != "gpal.duckdb")
    assert any(name.endswith(".tmp") for name in left), left  # kill -9 outlives no cleanup
    assert database.read_bytes() == before
    with duckdb.connect(str(database), read_only=True) as con:
        assert con.execute("SELECT count(*) FROM trials").fetchone() == (1,)

    result = gpal_in_process(*_build_args(good_trace, database), cwd=database.parent)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in database.parent.iterdir()) == ["gpal.duckdb"]
    assert database.read_bytes() != before  # rebuilt (its build table says when)


def test_a_second_build_of_the_same_database_is_refused(good_trace: Path, database: Path) -> None:
    """While one build holds the database's lock, another writes nothing and removes no
    temporary file of the first (the first's is not a leftover)."""
    before = database.read_bytes()
    with sole_writer(database):
        first = temporary_name(database)
        result = gpal_in_process(*_build_args(good_trace, database), cwd=database.parent)
        assert first.exists()
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1, lines
    assert f"is being written by another process (PID {os.getpid()})" in lines[0]
    assert database.read_bytes() == before
    first.unlink()
    assert sorted(p.name for p in database.parent.iterdir()) == ["gpal.duckdb"]


def test_the_receipt_describes_the_database_until_it_changes(
    good_trace: Path, database: Path
) -> None:
    receipt = database.with_name("gpal.duckdb.receipt.json")
    args = [*_build_args(good_trace, database), "--receipt", str(receipt)]
    result = gpal_in_process(*args, cwd=database.parent)
    assert result.returncode == 0, result.stderr
    record = json.loads(receipt.read_text())
    assert record["rows"]["trials"] == 1 and record["bytes"] == database.stat().st_size
    assert receipt_problem(receipt, database) is None

    database.write_bytes(database.read_bytes() + b"\0")
    assert "differs from the database its build wrote" in str(receipt_problem(receipt, database))
    database.unlink()
    assert receipt_problem(receipt, database) == f"{database} is missing"


# --- in the pipeline ---------------------------------------------------------------------

#: The build rule's output: what a run that only rebuilds the database targets.
RECEIPT = f"{TINY_RESULTS}/gpal.duckdb.receipt.json"


def _rerun_with_base_seed(trace: Path, base_seed: int) -> None:
    """Rewrite ``trace`` as if its trial had been run with another base seed (its rows
    unchanged): a trace the run's settings refuse, that the trace checks pass."""
    table = pq.read_table(trace)
    meta = dict(table.schema.metadata)
    config = json.loads(meta[b"gpal.trial_config"])
    meta[b"gpal.trial_config"] = json.dumps({**config, "base_seed": base_seed}).encode()
    pq.write_table(table.replace_schema_metadata(meta), trace)


def _trials(database: Path) -> int:
    with duckdb.connect(str(database), read_only=True) as con:
        return int(con.execute("SELECT count(*) FROM trials").fetchone()[0])  # type: ignore[index]


def _answers_during(proc: subprocess.Popen[bytes], database: Path) -> list[object]:
    """Query ``database`` from a second, read-only connection again and again until
    ``proc`` ends: each answer (its trial count) or the error it met."""
    answers: list[object] = []
    while proc.poll() is None:
        try:
            answers.append(_trials(database))
        except duckdb.Error as err:
            answers.append(f"{type(err).__name__}: {err}")
        time.sleep(0.02)
    return answers


@pytest.mark.pipeline
def test_the_pipeline_keeps_the_last_good_database_readable(tiny_run: Path, tmp_path: Path) -> None:
    workdir = tmp_path / "run"
    shutil.copytree(tiny_run, workdir, symlinks=True)
    results = workdir / TINY_RESULTS
    database = results / "gpal.duckdb"
    trials = len(trace_digest(workdir))
    before = database.read_bytes()

    # (a) a trace run with other settings: the build is refused, the database stays
    trace = sorted((results / "traces").rglob("strategy=gpal/**/*.parquet"))[0]
    original = trace.read_bytes()
    _rerun_with_base_seed(trace, 7)
    refused = snakemake(workdir, "-j1", RECEIPT, check=False)
    assert refused.returncode != 0
    log = (results / "logs" / "build_database.log").read_text()
    assert "was run with base_seed=7" in log, log
    assert database.read_bytes() == before
    assert _trials(database) == trials

    # (b) the trace restored, a rebuild: the old database answers until the new one is
    # in place; (c) the rebuild removes what a killed build left
    trace.write_bytes(original)
    leftover = temporary_name(database)
    leftover.with_name(f"{leftover.name}.wal").write_bytes(b"a killed build's log")
    (results / ".gpal.duckdb.lock").write_text("12345\n")
    command = [sys.executable, "-m", "snakemake", "-j1", RECEIPT, "--configfile", TINY]
    with (tmp_path / "rebuild.log").open("wb") as out:
        proc = subprocess.Popen(
            command, cwd=workdir, env=snakemake_env(), stdout=out, stderr=subprocess.STDOUT
        )
        answers = _answers_during(proc, database)
    assert proc.returncode == 0, (tmp_path / "rebuild.log").read_text()[-3000:]
    assert "build_database" in (tmp_path / "rebuild.log").read_text()
    assert len(answers) >= 10 and set(answers) == {trials}, answers
    assert database.read_bytes() != before  # the new database replaced it
    hidden = sorted(p.name for p in results.iterdir() if p.name.startswith(".gpal.duckdb"))
    assert hidden == []
    assert receipt_problem(workdir / RECEIPT, database) is None

    # a database deleted by hand is rebuilt (Snakemake sees only the receipt)
    database.unlink()
    rerun = snakemake(workdir, "-j1", RECEIPT)
    assert f"{TINY_RESULTS}/gpal.duckdb is missing: it is rebuilt" in rerun.stderr
    assert _trials(database) == trials
