"""Folders a test makes hostile: a small tmpfs to fill, and a folder no file can be
created in even by root (whom permission bits do not stop). Both need root (or the
capability named); elsewhere the test fails, saying so, and is not skipped."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest


def _run_or_fail(command: list[str], needed_by: str, capability: str) -> None:
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        pytest.fail(
            f"`{' '.join(command)}` failed ({done.stderr.strip()}): {needed_by} need root "
            f"(or {capability}); they are not skipped"
        )


@contextmanager
def tmpfs(mount: Path, options: str, needed_by: str) -> Iterator[Path]:
    """A tmpfs with mount ``options`` (e.g. ``size=4m``) on the existing folder ``mount``,
    unmounted afterwards; ``needed_by`` names the tests that need it."""
    _run_or_fail(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(mount)], needed_by,
                 "CAP_SYS_ADMIN")  # fmt: skip
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


@contextmanager
def unwritable(folder: Path, needed_by: str) -> Iterator[Path]:
    """The existing ``folder`` made immutable (``chattr +i``): creating a file in it fails
    with EPERM for root too, while looking a file up still answers "no such file", as in a
    folder without write permission. Made mutable again afterwards."""
    _run_or_fail(["chattr", "+i", str(folder)], needed_by, "CAP_LINUX_IMMUTABLE")
    try:
        yield folder
    finally:
        subprocess.run(["chattr", "-i", str(folder)], check=False)
