"""Run the real Snakefile on a copy of the workflow in a temporary folder.

Each run copies ``Snakefile``, ``workflow/`` and ``tests/config/`` (never data or
results), so tests see exactly what a user's clone holds, and runs Snakemake with
the interpreter of the test session, ``gpal`` on the PATH.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import duckdb
import pandas as pd
import pyarrow.parquet as pq

from gpal.trace_schema import TIMING_COLUMNS

REPO = Path(__file__).resolve().parents[1]
TINY = "tests/config/tiny.yaml"
#: The results folder the tiny config names.
TINY_RESULTS = "results/tiny"


def shared_mirror() -> Path:
    """The raw-data mirror: GPAL_RAW_MIRROR, else ``../shared/data`` beside the repository."""
    env = os.environ.get("GPAL_RAW_MIRROR")
    return Path(env).resolve() if env else (REPO.parent / "shared" / "data").resolve()


def copy_workflow(dest: Path) -> Path:
    """A fresh copy of the workflow (Snakefile, workflow/, tests/config/) in ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy2(REPO / "Snakefile", dest / "Snakefile")
    shutil.copytree(REPO / "workflow", dest / "workflow", dirs_exist_ok=True)
    shutil.copytree(REPO / "tests" / "config", dest / "tests" / "config", dirs_exist_ok=True)
    return dest


def run_gpal(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """Run the ``gpal`` command (the installed script, else ``python -m gpal.cli``)."""
    script = shutil.which("gpal", path=sysconfig.get_path("scripts"))
    command = [script] if script else [sys.executable, "-m", "gpal.cli"]
    return subprocess.run(
        [*command, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout
    )


def snakemake_env(mirror: Path | None = None) -> dict[str, str]:
    """The test session's environment, this interpreter first on PATH, and the mirror
    (``mirror``, else :func:`shared_mirror`)."""
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["GPAL_RAW_MIRROR"] = str(mirror or shared_mirror())
    return env


def snakemake(
    workdir: Path,
    *args: str,
    configfile: str | None = TINY,
    timeout: float = 900,
    check=True,
    mirror: Path | None = None,
) -> subprocess.CompletedProcess[str]:
    """Run ``snakemake`` in ``workdir`` with the tiny config (unless told otherwise) and
    the raw-data mirror ``mirror`` (default: the shared one)."""
    command = [sys.executable, "-m", "snakemake", *args]
    if configfile:
        command += ["--configfile", configfile]
    result = subprocess.run(
        command,
        cwd=workdir,
        env=snakemake_env(mirror),
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    if check and result.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed:\n{result.stderr[-4000:]}")
    return result


def query(workdir: Path, sql: str, results: str = TINY_RESULTS) -> pd.DataFrame:
    """Run SQL against the database of a run's results folder (``results``, default the
    tiny config's), from the run folder (trace paths are relative)."""
    cwd = os.getcwd()
    os.chdir(workdir)
    try:
        with duckdb.connect(f"{results}/gpal.duckdb", read_only=True) as con:
            return con.execute(sql).df()
    finally:
        os.chdir(cwd)


def trace_digest(workdir: Path, results: str = TINY_RESULTS) -> dict[str, str]:
    """SHA-256 of every trace's data (all columns but timing ones) in a run's results
    folder (default the tiny config's), keyed by relative path."""
    digests = {}
    for path in sorted((workdir / results / "traces").rglob("*.parquet")):
        table = pq.read_table(path)
        table = table.drop_columns([c for c in TIMING_COLUMNS if c in table.column_names])
        frame = table.to_pandas()
        digests[str(path.relative_to(workdir))] = hashlib.sha256(
            pd.util.hash_pandas_object(frame, index=True).to_numpy().tobytes()
        ).hexdigest()
    return digests


def metrics_of(workdir: Path) -> pd.DataFrame:
    return query(workdir, "SELECT * FROM metrics ORDER BY surface, strategy, horizon, seed")
