"""Run the real Snakefile on a copy of the workflow in a temporary folder.

Each run copies ``Snakefile``, ``profiles/``, ``workflow/`` and ``tests/config/`` (never
data or results), so tests see exactly what a user's clone holds, and runs Snakemake with
the interpreter of the test session, ``gpal`` on the PATH.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import io
import os
import shutil
import subprocess
import sys
import sysconfig
import traceback
from collections.abc import Callable
from pathlib import Path

import duckdb
import pandas as pd
import pyarrow.parquet as pq
import pytest

from gpal.traces.schema import TIMING_COLUMNS

REPO = Path(__file__).resolve().parents[1]
TINY = "tests/config/tiny.yaml"
#: The results folder the tiny config names.
TINY_RESULTS = "results/tiny"
#: The tiny config cut to its noisy parabola (merged over TINY): the trials of that
#: surface, settings unchanged, so their traces equal the tiny run's.
PARABOLA = (TINY, "tests/config/tiny_parabola.yaml")
PARABOLA_RESULTS = "results/tiny_parabola"
PARABOLA_SURFACE = "parabola_noisy"
#: The tiny config cut to two trials on its lunar crop (a whole study, every rule).
TWO_TRIALS = (TINY, "tests/config/tiny_two_trials.yaml")
TWO_TRIALS_RESULTS = "results/tiny_two_trials"
TWO_TRIALS_SURFACE = "lunar_3km"


#: What Snakemake prints first in every run beside the workflow profile (profiles/default):
#: its own note of the profile it read, not part of any error of gpal's.
PROFILE_NOTICE = (
    "Using workflow specific profile profiles/default for setting default command line arguments."
)


def stderr_lines(stderr: str) -> list[str]:
    """The non-blank lines of a Snakemake run's stderr after Snakemake's note of the
    workflow profile (:data:`PROFILE_NOTICE`), which comes first when it comes."""
    lines = [line for line in stderr.splitlines() if line.strip()]
    return lines[1:] if lines[:1] == [PROFILE_NOTICE] else lines


def shared_mirror() -> Path:
    """The raw-data mirror: GPAL_RAW_MIRROR, else ``../shared/data`` beside the repository."""
    env = os.environ.get("GPAL_RAW_MIRROR")
    return Path(env).resolve() if env else (REPO.parent / "shared" / "data").resolve()


def copy_workflow(dest: Path) -> Path:
    """A fresh copy of the workflow (Snakefile, profiles/, workflow/, tests/config/) in
    ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy2(REPO / "Snakefile", dest / "Snakefile")
    shutil.copytree(REPO / "profiles", dest / "profiles", dirs_exist_ok=True)
    shutil.copytree(REPO / "workflow", dest / "workflow", dirs_exist_ok=True)
    shutil.copytree(REPO / "tests" / "config", dest / "tests" / "config", dirs_exist_ok=True)
    return dest


def gpal_command() -> list[str]:
    """The ``gpal`` command: the script installed beside this interpreter, else
    ``python -m gpal.cli``."""
    script = shutil.which("gpal", path=sysconfig.get_path("scripts"))
    return [script] if script else [sys.executable, "-m", "gpal.cli"]


def run_gpal(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """Run the ``gpal`` command (:func:`gpal_command`) as a subprocess, output captured."""
    return subprocess.run(
        [*gpal_command(), *args], cwd=cwd, capture_output=True, text=True, timeout=timeout
    )


def gpal_in_process(
    *args: str, cwd: Path, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """Run ``gpal args`` as :func:`run_gpal` does, but in this process
    (``gpal.cli.main``, what the command calls): in ``cwd``, in environment ``env`` if
    given, output captured. The exit status is that of ``SystemExit`` (0 without one);
    an exception that escapes ``main`` is printed as a traceback with status 1, as the
    interpreter would. For message, output and exit-status checks; a ``--plugin`` it
    loads stays registered in this process until the test unloads it
    (:func:`gpal.strategies.plugins.unload_plugin`); the real process's own exit
    (signals that kill it, interpreter faults) stays with :func:`run_gpal`.
    """
    from gpal.cli import main

    out, err = io.StringIO(), io.StringIO()
    saved_env, saved_cwd = dict(os.environ), os.getcwd()
    status = 0
    try:
        if env is not None:
            os.environ.clear()
            os.environ.update(env)
        os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main(list(args))
            except SystemExit as exit_:
                if isinstance(exit_.code, str):
                    print(exit_.code, file=sys.stderr)
                status = exit_.code if isinstance(exit_.code, int) else int(exit_.code is not None)
            except Exception:
                traceback.print_exc()
                status = 1
    finally:
        os.chdir(saved_cwd)
        os.environ.clear()
        os.environ.update(saved_env)
    return subprocess.CompletedProcess(["gpal", *args], status, out.getvalue(), err.getvalue())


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
    configfile: str | tuple[str, ...] | None = TINY,
    timeout: float = 900,
    check=True,
    mirror: Path | None = None,
) -> subprocess.CompletedProcess[str]:
    """Run ``snakemake`` in ``workdir`` with the tiny config (unless told otherwise: one
    config file or several, merged in order) and the raw-data mirror ``mirror``
    (default: the shared one)."""
    command = [sys.executable, "-m", "snakemake", *args]
    if configfile:
        files = [configfile] if isinstance(configfile, str) else list(configfile)
        command += ["--configfile", *files]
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


def trace_digest(
    workdir: Path, results: str = TINY_RESULTS, surface: str | None = None
) -> dict[str, str]:
    """SHA-256 of every trace's data (all columns but timing ones) in a run's results
    folder (default the tiny config's), or of one surface's traces, keyed by the path
    within the traces folder (``surface=.../strategy=.../horizon=.../seed=N.parquet``)."""
    digests = {}
    traces = workdir / results / "traces"
    for path in sorted(traces.glob(f"surface={surface or '*'}/**/*.parquet")):
        table = pq.read_table(path)
        table = table.drop_columns([c for c in TIMING_COLUMNS if c in table.column_names])
        frame = table.to_pandas()
        digests[str(path.relative_to(traces))] = hashlib.sha256(
            pd.util.hash_pandas_object(frame, index=True).to_numpy().tobytes()
        ).hexdigest()
    return digests


def metrics_of(
    workdir: Path, results: str = TINY_RESULTS, surface: str | None = None
) -> pd.DataFrame:
    """The ``metrics`` table of a run's results folder (or one surface's rows), in key
    order."""
    where = f"WHERE surface = '{surface}'" if surface else ""
    sql = f"SELECT * FROM metrics {where} ORDER BY surface, strategy, horizon, seed"
    return query(workdir, sql, results)


def built_once(
    tmp_path_factory: pytest.TempPathFactory, name: str, build: Callable[[Path], None]
) -> Path:
    """``build(folder)`` run once per test session, even across pytest-xdist workers.

    The folder lies in the session's base temporary folder, shared by every worker of the
    session (the one above a worker's own); an exclusive lock makes the other workers wait
    for the first, and a marker written last tells them the build finished. A build that
    failed is tried again by the next worker that needs it (and fails there too).
    """
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent
    folder, done = base / name, base / f"{name}.done"
    with (base / f"{name}.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            shutil.rmtree(folder, ignore_errors=True)
            build(folder)
            done.touch()
    return folder
