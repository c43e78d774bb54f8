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
"""

from __future__ import annotations

import errno
import os
import signal
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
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
