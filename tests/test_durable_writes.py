"""Every output is written whole or not at all, readable as the umask allows.

- On a full disk (a small tmpfs, filled) each writing command fails with one line
  naming the file and the fix, exit status 2, and the previous file stays byte for byte;
  no temporary file is left. `gpal build-db` in particular must not report success
  over a database without tables.
- A new database is checkpointed, reopened and checked before it replaces the old one.
- Files get the mode the user's umask allows (not 0600 from a temporary-file helper).
"""

from __future__ import annotations

import errno
import hashlib
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import duckdb
import numpy as np
import pytest
from folders import tmpfs
from rasterio.transform import Affine
from rasters import write_geotiff
from workflow_runs import gpal_in_process

import gpal.database.write
from gpal.database.build import build_database

PREVIOUS = b"the previous version of this file\n"
FAKE_RAW = b"raw bytes standing in for a raster\n" * 64


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 4 MiB tmpfs (see :func:`folders.tmpfs`)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    with tmpfs(mount, "size=4m", "the full-disk tests") as disk:
        yield disk


def _fill(disk: Path) -> None:
    """Use up every free byte of ``disk`` (empty files can still be created on a tmpfs)."""
    fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        for size in (65536, 4096, 1):
            try:
                while True:
                    os.write(fd, b"\0" * size)
            except OSError as err:
                assert err.errno == errno.ENOSPC
    finally:
        os.close(fd)


def _inputs(good_trace: Path) -> dict[str, Path]:
    """The files the writing commands read: a trace, its surface, a database, a raw file,
    a raw elevation raster."""
    root = good_trace.parent.parent
    surface = root / "surfaces" / "tiny.parquet"
    database = root / "inputs" / "gpal.duckdb"
    build_database([good_trace], [surface], database)
    mirror = root / "mirror"
    mirror.mkdir()
    (mirror / "fake.tif").write_bytes(FAKE_RAW)
    elevation = write_geotiff(
        root / "raw_dem.tif",
        np.arange(64.0).reshape(8, 8),
        Affine(240.0, 0.0, 0.0, 0.0, -240.0, 0.0),
        "+proj=stere +lat_0=-90 +lon_0=0 +R=1737400 +units=m +no_defs",
    )
    return {
        "trace": good_trace,
        "surface": surface,
        "database": database,
        "mirror": mirror,
        "elevation": elevation,
    }


#: command name -> (output file name, gpal arguments given the inputs and the output)
COMMANDS: dict[str, tuple[str, Callable[[dict[str, Path], Path], list[str]]]] = {
    "build-db": (
        "gpal.duckdb",
        lambda i, out: [
            "build-db", "--traces", str(i["trace"]), "--surfaces", str(i["surface"]),
            "--out", str(out),
        ],
    ),
    "grid-surface": (
        "parabola.parquet",
        lambda i, out: ["grid-surface", "--surface", "parabola", "--out", str(out)],
    ),
    "trial": (
        "trace.parquet",
        lambda i, out: [
            "trial", "--surface", "tiny", "--surface-file", str(i["surface"]),
            "--strategy", "spiral", "--horizon", "1", "--seed", "0", "--out", str(out),
        ],
    ),
    "check-traces": (
        "traces_ok.txt",
        lambda i, out: ["check-traces", str(i["trace"]), "--out", str(out)],
    ),
    "plot": (
        "surfaces.png",
        lambda i, out: ["plot", "surfaces", "--database", str(i["database"]), "--out", str(out)],
    ),
    "query": (
        "trials.csv",
        lambda i, out: [
            "query", "--database", str(i["database"]), "--format", "csv", "--out", str(out),
            "SELECT * FROM trials",
        ],
    ),
    "derive-dem": (
        "dem.tif",
        lambda i, out: ["derive-dem", "--source", str(i["elevation"]), "--out", str(out)],
    ),
    "obtain-raw": (
        "fake.tif",
        lambda i, out: [
            "obtain-raw", "--name", "fake.tif", "--sha256", hashlib.sha256(FAKE_RAW).hexdigest(),
            "--mirror", str(i["mirror"]), "--out", str(out),
        ],
    ),
}  # fmt: skip


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_full_disk_is_one_line_and_keeps_the_previous_file(
    command: str, good_trace: Path, small_disk: Path
) -> None:
    name, arguments = COMMANDS[command]
    inputs = _inputs(good_trace)
    out = small_disk / "out" / name
    out.parent.mkdir()
    out.write_bytes(PREVIOUS)
    _fill(small_disk)
    result = gpal_in_process(*arguments(inputs, out), cwd=good_trace.parent)
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert lines[-1].startswith("gpal: error: "), result.stderr
    assert "Traceback" not in result.stderr
    assert str(out) in lines[-1] and "no space left on device" in lines[-1].lower(), lines[-1]
    assert "free space" in lines[-1]
    assert out.read_bytes() == PREVIOUS
    assert sorted(p.name for p in out.parent.iterdir()) == [name]


def test_the_same_commands_succeed_with_space(good_trace: Path, small_disk: Path) -> None:
    """The full-disk cases fail because of the disk, not because of their arguments."""
    inputs = _inputs(good_trace)
    for name, arguments in COMMANDS.values():
        out = small_disk / "out" / name
        result = gpal_in_process(*arguments(inputs, out), cwd=good_trace.parent)
        assert result.returncode == 0, result.stderr
        assert out.stat().st_size > 0
    assert sorted(p.name for p in (small_disk / "out").iterdir()) == sorted(
        name for name, _ in COMMANDS.values()
    )


def _tables(path: Path) -> dict[str, int]:
    with duckdb.connect(str(path), read_only=True) as con:
        names = [r[0] for r in con.execute("SELECT table_name FROM duckdb_tables()").fetchall()]
        return {n: con.execute(f"SELECT count(*) FROM {n}").fetchone()[0] for n in names}


def test_a_database_that_reads_back_short_is_refused(
    good_trace: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The check after the checkpoint compares row counts: a file that lost rows (here a
    table emptied behind the writer's back) never replaces the database."""
    from gpal.database.read import DatabaseError

    root = good_trace.parent.parent
    surface = root / "surfaces" / "tiny.parquet"
    out = root / "results" / "gpal.duckdb"
    build_database([good_trace], [surface], out)
    before = out.read_bytes()
    assert _tables(out)["surface_cells"] == 25
    real_connect = duckdb.connect

    def connect(path: str, read_only: bool = False, **options) -> duckdb.DuckDBPyConnection:
        if read_only:  # the verifying reopen: lose the cells first
            with real_connect(path, **options) as con:
                con.execute("DELETE FROM surface_cells")
        return real_connect(path, read_only=read_only, **options)

    monkeypatch.setattr(gpal.database.write.duckdb, "connect", connect)
    with pytest.raises(DatabaseError, match="surface_cells"):
        build_database([good_trace], [surface], out)
    assert out.read_bytes() == before
    assert sorted(p.name for p in out.parent.iterdir()) == ["gpal.duckdb"]


def test_a_build_leaves_another_writers_temporary_file_alone(good_trace: Path) -> None:
    """Temporary names are unique: a build does not delete or reuse the temporary file
    of another build writing the same database at the same time."""
    root = good_trace.parent.parent
    out = root / "results" / "gpal.duckdb"
    other = out.parent / ".gpal.duckdb.tmp"  # another writer's file, mid-write
    out.parent.mkdir()
    other.write_bytes(PREVIOUS)
    build_database([good_trace], [root / "surfaces" / "tiny.parquet"], out)
    assert other.read_bytes() == PREVIOUS
    assert sorted(p.name for p in out.parent.iterdir()) == [other.name, out.name]
    assert _tables(out)["trials"] == 1


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_outputs_follow_the_umask(umask: int, good_trace: Path, tmp_path: Path) -> None:
    inputs = _inputs(good_trace)
    old = os.umask(umask)
    try:
        for command, (name, arguments) in COMMANDS.items():
            out = tmp_path / "out" / name
            result = gpal_in_process(*arguments(inputs, out), cwd=good_trace.parent)
            assert result.returncode == 0, result.stderr
            mode = out.stat().st_mode & 0o777
            assert mode == 0o666 & ~umask, (command, oct(mode))
    finally:
        os.umask(old)
