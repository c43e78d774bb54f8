"""Obtain a raw input file from a local mirror or its upstream URL, checksum-verified.

The mirror is searched recursively by file name, so a copy of the upstream folder
layout works as is. The file is written atomically to its
destination only after its SHA-256 matches, so a bad download leaves nothing behind.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import urllib.error
import urllib.request
from pathlib import Path

from gpal.files import atomic_path

CHUNK = 1 << 20


class RawInputError(ValueError):
    """A raw input cannot be obtained or fails its checksum; the message says how to fix it."""


#: The environment variable naming a local raw-data mirror (the config's ``raw_mirror``
#: for commands run outside the workflow).
MIRROR_ENV = "GPAL_RAW_MIRROR"


def mirror_dir(explicit: str | Path | None) -> Path | None:
    """The raw-data folder a command reads: ``explicit`` if given, else $GPAL_RAW_MIRROR,
    else None (the upstream URLs)."""
    chosen = explicit or os.environ.get(MIRROR_ENV)
    return Path(chosen) if chosen else None


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def find_in_mirror(mirror: Path, name: str) -> Path | None:
    """The first file called ``name`` anywhere under ``mirror`` (sorted, so deterministic)."""
    hits = sorted(p for p in Path(mirror).rglob(name) if p.is_file())
    return hits[0] if hits else None


def _download(url: str, dest: Path, timeout: float) -> None:
    try:
        with urllib.request.urlopen(url, timeout=timeout) as response, open(dest, "wb") as out:
            shutil.copyfileobj(response, out, CHUNK)
    except (urllib.error.URLError, OSError, ValueError) as err:
        reason = getattr(err, "reason", err)
        raise RawInputError(
            f"cannot download {url} ({reason}): set raw_mirror (config or GPAL_RAW_MIRROR) "
            "to a folder that holds the file"
        ) from None


def source_problem(
    name: str, mirror: Path | None, url: str | None, timeout: float = 10.0
) -> str | None:
    """Why ``name`` cannot be obtained (one line naming the file, its URL and the fix),
    or None when the mirror holds it or its URL answers (any reply but "not found").

    Lets a workflow stop before any job runs, instead of deep in a job's log, on a
    machine that has neither a mirror nor network access. Only the URL's headers are
    fetched (a HEAD request), not the file.
    """
    if mirror and Path(mirror).is_dir() and find_in_mirror(Path(mirror), name):
        return None
    if not mirror:
        where = "no mirror set"
    elif not Path(mirror).is_dir():
        where = f"mirror {mirror} does not exist"
    else:
        where = f"not in the mirror {mirror}"
    fix = "set GPAL_RAW_MIRROR=DIR (or raw_mirror in the config) to a folder holding it"
    if not url:
        return f"raw file {name}: {where} and it has no upstream URL: {fix}"
    try:
        with urllib.request.urlopen(urllib.request.Request(url, method="HEAD"), timeout=timeout):
            return None
    except urllib.error.HTTPError as err:  # the network works; only a missing file is final
        if err.code not in (404, 410):
            return None
        return f"raw file {name}: {where} and {url} answers HTTP {err.code}: {fix}"
    except (urllib.error.URLError, OSError, ValueError) as err:
        reason = " ".join(str(getattr(err, "reason", err)).split())
        return f"raw file {name}: {where} and {url} cannot be reached ({reason}): {fix}"


def obtain(
    name: str,
    sha256: str,
    dest: Path,
    mirror: Path | None = None,
    url: str | None = None,
    timeout: float = 60.0,
) -> str:
    """Copy ``name`` from ``mirror`` (preferred) or download it from ``url`` into ``dest``.

    Returns where the file came from. Raises :class:`RawInputError` if neither source
    has it or its SHA-256 differs from ``sha256``.
    """
    dest = Path(dest)
    source = find_in_mirror(mirror, name) if mirror and Path(mirror).is_dir() else None
    if source is None and not url:
        where = f"mirror {mirror}" if mirror else "no mirror configured"
        raise RawInputError(
            f"raw file {name} not found ({where}) and it has no upstream URL: set raw_mirror "
            "(config or GPAL_RAW_MIRROR) to a folder holding it"
        )
    with atomic_path(dest, suffix=".part") as tmp:  # a failure leaves dest as it was
        if source is not None:
            shutil.copyfile(source, tmp)
            origin = str(source)
        else:
            assert url is not None
            _download(url, tmp, timeout)
            origin = url
        actual = sha256_of(tmp)
        if actual != sha256.lower():
            raise RawInputError(
                f"checksum mismatch for {name} from {origin}: sha256 {actual}, expected "
                f"{sha256}; replace the file with the published one (see data/README.md)"
            )
    return origin
