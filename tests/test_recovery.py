"""The pipeline's recovery paths do what the README says, on a copy of the tiny run.

- A trace deleted after the database was built (the fix `check_traces` prescribes for
  a bad trace) is re-made by the next `snakemake -j2`, identical, and the database
  is rebuilt with it.
- Where the raw files come from does not decide whether they are fetched again: a
  mirror moved to another folder reruns nothing, and a mirror with corrupt copies
  never deletes the verified files in data/raw/.
"""

from __future__ import annotations

import hashlib
import shutil
from collections.abc import Iterable
from pathlib import Path

import pytest
from workflow_runs import TINY_RESULTS, query, snakemake, trace_digest

pytestmark = pytest.mark.pipeline


def _copy(tiny_run: Path, dest: Path) -> Path:
    shutil.copytree(tiny_run, dest, symlinks=True)
    return dest


def _raw_digests(workdir: Path) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted((workdir / "data" / "raw").iterdir())
    }


def _corrupt_mirror(folder: Path, names: Iterable[str]) -> Path:
    """A mirror holding a file of each name that is not the published one."""
    folder.mkdir()
    for name in names:
        (folder / name).write_bytes(b"not the published raster")
    return folder


def test_a_deleted_trace_is_re_made_by_the_next_run(tiny_run: Path, tmp_path: Path) -> None:
    workdir = _copy(tiny_run, tmp_path / "deleted")
    before = trace_digest(workdir)
    name = "surface=parabola_noisy/strategy=spiral/horizon=2/seed=0.parquet"
    assert name in before
    (workdir / TINY_RESULTS / "traces" / name).unlink()
    result = snakemake(workdir, "-j2")
    assert "trial_spiral" in result.stderr and "build_database" in result.stderr
    assert trace_digest(workdir) == before  # re-made, identical in every non-timing column
    trials = "SELECT count(DISTINCT (surface, strategy, horizon, seed)) AS n FROM traces"
    assert query(workdir, trials).n.iloc[0] == len(before)  # the view reads every trace


def test_a_moved_mirror_reruns_nothing(tiny_run: Path, tmp_path: Path) -> None:
    workdir = _copy(tiny_run, tmp_path / "moved")
    moved = tmp_path / "elsewhere" / "mirror"
    moved.mkdir(parents=True)
    for raw in (workdir / "data" / "raw").iterdir():
        shutil.copy2(raw, moved / raw.name)
    result = snakemake(workdir, "-n", mirror=moved)
    assert "Nothing to be done" in result.stdout + result.stderr, result.stdout[-3000:]


def test_a_corrupt_mirror_never_deletes_a_verified_raw_file(tiny_run: Path, tmp_path: Path) -> None:
    workdir = _copy(tiny_run, tmp_path / "corrupt")
    before = _raw_digests(workdir)
    corrupt = _corrupt_mirror(tmp_path / "corrupt_mirror", before)
    result = snakemake(workdir, "-j2", mirror=corrupt, check=False)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "Nothing to be done" in result.stdout + result.stderr
    assert _raw_digests(workdir) == before


def test_a_forced_rerun_from_a_corrupt_mirror_keeps_the_verified_raw_files(
    tiny_run: Path, tmp_path: Path
) -> None:
    """Snakemake deletes an output before it reruns the job (here forced; a changed rule
    does the same): the verified copies restore the raw files, the corrupt mirror is
    never used."""
    workdir = _copy(tiny_run, tmp_path / "forced")
    before = _raw_digests(workdir)
    corrupt = _corrupt_mirror(tmp_path / "corrupt_mirror", before)
    args = ("-j2", "--forcerun", "obtain_raw", "--until", "obtain_raw")
    result = snakemake(workdir, *args, mirror=corrupt, check=False)
    assert result.returncode == 0, result.stderr[-3000:]
    assert _raw_digests(workdir) == before
