"""Atomic, durable file writes: the one way gpal puts a result file in place.

Every output (trace, surface, table, figure, raw file, database, flag) is written to a
unique hidden temporary file beside its destination, flushed to disk (fsync), given
the permissions the user's umask allows, and only then renamed over the destination;
the folder is fsynced so the rename survives a power loss. A unique temporary name
lets two writers of the same file run side by side without clobbering each other's
half-written file. On any failure the temporary file is removed and the previous
destination stays exactly as it was; an operating-system error (a full disk, a
read-only folder) becomes a one-line :class:`WriteError` naming the file and the fix.
Files that belong together (a report's page, table and headline) are written as one set
(:func:`write_texts`): all new or all old, whatever interrupts the writing.

A writer that may be killed outright (``kill -9``, which no cleanup outlives) and whose
temporary file is large (the results database) writes under :func:`sole_writer`: one
writer of the file at a time, and what a killed writer left is removed when the next
one starts.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import signal
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd


class WriteError(ValueError):
    """An output file could not be written; the message names it and says what to do."""


def current_umask() -> int:
    """The process's umask (read by setting and restoring it; there is no getter)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_error(path: Path, err: OSError) -> WriteError:
    """The one-line error for an operating-system failure while writing ``path``."""
    path = Path(path)
    reason = err.strerror or str(err).splitlines()[0]
    if err.errno in (errno.ENOSPC, errno.EDQUOT) or "No space left" in str(err):
        fix = f"free space on the file system of {path.parent} (or choose another folder) and rerun"
    else:
        fix = f"make {path.parent} writable (or choose another folder) and rerun"
    return WriteError(f"cannot write {path} ({reason}): {fix}; the previous file is untouched")


def fsync_path(path: Path) -> None:
    """Flush a file's (or folder's) data to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def temporary_name(path: Path, suffix: str = ".tmp") -> Path:
    """A new, unique, hidden name beside ``path`` (the file exists, empty, mode 0600)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    except OSError as err:
        raise write_error(path, err) from None
    os.close(fd)
    return Path(tmp)


#: The random part :func:`tempfile.mkstemp` puts between a temporary name's prefix and
#: suffix (eight of these characters).
MKSTEMP_RANDOM = "[a-z0-9_]{8}"


def leftover_temporaries(path: Path, suffix: str = ".tmp") -> list[Path]:
    """The files :func:`temporary_name` (``path``, ``suffix``) may have made beside
    ``path``, and their companions (a name that goes on after the suffix, e.g. DuckDB's
    ``.wal``): whatever a writer killed before its cleanup left behind."""
    path = Path(path)
    name = re.compile(
        rf"\.{re.escape(path.name)}\.{MKSTEMP_RANDOM}{re.escape(suffix)}(\..+)?", re.ASCII
    )
    if not path.parent.is_dir():
        return []
    return sorted(p for p in path.parent.iterdir() if name.fullmatch(p.name))


def lock_name(path: Path) -> Path:
    """The hidden lock file of ``path``'s writer (:func:`sole_writer`)."""
    path = Path(path)
    return path.with_name(f".{path.name}.lock")


def _locked(lock: Path) -> int:
    """An open descriptor of ``lock`` holding its exclusive lock, or -1 if another process
    holds it. Retried while the file locked is not the one under that name any more (its
    holder removed it on finishing, after this process opened it)."""
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return -1
        try:
            if os.stat(lock).st_ino == os.fstat(fd).st_ino:
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)


@contextmanager
def sole_writer(path: Path, suffix: str = ".tmp") -> Iterator[None]:
    """Write ``path`` as its only writer: hold the lock :func:`lock_name` for the block,
    and first remove the :func:`leftover_temporaries` of ``path`` (no live writer owns
    one: it would hold the lock). Another process holding the lock is a one-line
    :class:`WriteError` naming its PID, before anything is written; the lock file is
    removed when the block ends (one a killed writer left is taken over)."""
    path = Path(path)
    lock = lock_name(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = _locked(lock)
    except OSError as err:
        raise write_error(path, err) from None
    if fd < 0:
        holder = lock.read_text().strip() if lock.is_file() else "unknown"
        raise WriteError(
            f"{path} is being written by another process (PID {holder or 'unknown'}): let "
            "it finish (or stop it), then rerun"
        )
    try:
        with suppress(OSError):  # the PID is for the message only (a full disk may refuse it)
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        try:
            for leftover in leftover_temporaries(path, suffix):
                leftover.unlink(missing_ok=True)
        except OSError as err:
            raise write_error(path, err) from None
        yield
    finally:
        lock.unlink(missing_ok=True)
        os.close(fd)


def finish(tmp: Path) -> None:
    """Ready the written temporary file ``tmp`` to be renamed: fsync, umask mode.

    The mode is what ``open()`` would have given a new file (0666 less the umask),
    because :func:`tempfile.mkstemp` creates its file readable by its owner only.
    """
    fsync_path(tmp)
    os.chmod(tmp, 0o666 & ~current_umask())


def commit(tmp: Path, path: Path) -> None:
    """Make the finished temporary file ``tmp`` the file ``path``: fsync, umask mode, rename."""
    finish(tmp)
    os.replace(tmp, path)
    fsync_path(Path(path).parent)


@contextmanager
def signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back inside the block; one that arrived meanwhile is
    delivered when the block ends (so a few renames are never cut in two)."""
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextmanager
def atomic_path(path: Path, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path`` durably.

    The writer must close what it wrote to the temporary path before the block ends.
    An exception inside the block (or while committing) removes the temporary file and
    leaves ``path`` untouched; an :class:`OSError` is raised as a :class:`WriteError`.
    """
    path = Path(path)
    tmp = temporary_name(path, suffix)
    try:
        yield tmp
        commit(tmp, path)
    except OSError as err:
        raise write_error(path, err) from None
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    """Write ``frame`` to ``path`` as CSV, without its index, atomically."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)


def write_texts(texts: Mapping[Path, str]) -> None:
    """Write each text to its path, the files as one set: every text is written to a
    temporary file beside its destination and flushed first; only then are all renamed
    over their destinations, one after the other with SIGINT and SIGTERM held back. A
    failure or an interruption while writing leaves every destination as it was, and no
    temporary file (an :class:`OSError` is raised as a :class:`WriteError`)."""
    temporaries: dict[Path, Path] = {}
    current = Path()
    try:
        for path, text in texts.items():
            current = Path(path)
            temporaries[current] = temporary_name(current)
            temporaries[current].write_text(text, encoding="utf-8")
            finish(temporaries[current])
        with signals_held():
            for current, tmp in temporaries.items():
                os.replace(tmp, current)
        for folder in {path.parent for path in temporaries}:
            fsync_path(folder)
    except OSError as err:
        raise write_error(current, err) from None
    finally:
        for tmp in temporaries.values():
            tmp.unlink(missing_ok=True)
