"""Obtain a raw input file from a local mirror or its upstream URL, checksum-verified.

The mirror is searched recursively by file name, so a copy of the upstream folder
layout works as is. The file is written atomically to its
destination only after its SHA-256 matches, so a bad download leaves nothing behind.
Every verified file is also kept, copied under its checksum, in a hidden folder beside
its own (:func:`verified_store`), and that copy is used, once its checksum is checked
again, before any mirror: the checksum decides whether a file is there, not where it
came from.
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
    """The SHA-256 of a file's bytes, as hex (read in chunks of ``CHUNK`` bytes)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def find_in_mirror(mirror: Path, name: str) -> Path | None:
    """The first file called ``name`` anywhere under ``mirror`` (sorted, so deterministic)."""
    hits = sorted(p for p in Path(mirror).rglob(name) if p.is_file())
    return hits[0] if hits else None


def verified_store(dest: Path) -> Path:
    """The folder keeping every raw file verified into ``dest``'s folder under its
    SHA-256: ``data/raw/X`` is kept as ``data/.raw.verified/<sha256>``.

    Snakemake deletes a job's output before it reruns the job (a forced rerun, a changed
    rule), so without this copy a rerun from a corrupt, wrong or missing mirror would
    lose a file that was already verified. It is a copy, not a hard link, so that a
    write into ``data/raw/X`` in place (a truncation, an editor) cannot reach it; the raw
    inputs are a few MB.
    """
    folder = Path(dest).parent
    return folder.with_name(f".{folder.name}.verified")


def kept_copy(dest: Path, sha256: str) -> Path | None:
    """The verified copy of ``dest`` with checksum ``sha256``, if kept and still intact."""
    kept = verified_store(dest) / sha256.lower()
    return kept if kept.is_file() and sha256_of(kept) == sha256.lower() else None


def keep_verified(dest: Path, sha256: str) -> None:
    """Copy the verified file ``dest`` into :func:`verified_store` under its checksum
    (atomically, so a failed copy leaves no partial one).

    Best effort: where the copy cannot be written the file is simply not kept (it can
    still be obtained from the mirror or its URL).
    """
    kept = verified_store(dest) / sha256.lower()
    try:
        kept.parent.mkdir(exist_ok=True)
        with atomic_path(kept, suffix=".part") as tmp:
            shutil.copyfile(dest, tmp)
    except OSError:
        pass


def _copy_from(source: Path, tmp: Path) -> None:
    """Copy the mirror's (or the kept) file ``source`` to ``tmp``; a source that cannot be
    read is a :class:`RawInputError` naming it (not a write error of the destination)."""
    try:
        reader = open(source, "rb")  # noqa: SIM115 - closed below, errors told apart
    except OSError as err:
        reason = err.strerror or str(err)
        raise RawInputError(
            f"raw file {source} cannot be read ({reason}): make it readable or remove it "
            "from the mirror"
        ) from None
    with reader, open(tmp, "wb") as out:
        shutil.copyfileobj(reader, out, CHUNK)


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
    """Copy ``name`` into ``dest`` from its verified copy (:func:`kept_copy`), else from
    ``mirror``, else download it from ``url``, and keep it (:func:`keep_verified`).

    Returns where the file came from. Raises :class:`RawInputError` if no source has
    it or its SHA-256 differs from ``sha256``.
    """
    dest = Path(dest)
    source = kept_copy(dest, sha256)
    if source is None and mirror and Path(mirror).is_dir():
        source = find_in_mirror(mirror, name)
    if source is None and not url:
        where = f"mirror {mirror}" if mirror else "no mirror configured"
        raise RawInputError(
            f"raw file {name} not found ({where}) and it has no upstream URL: set raw_mirror "
            "(config or GPAL_RAW_MIRROR) to a folder holding it"
        )
    with atomic_path(dest, suffix=".part") as tmp:  # a failure leaves dest as it was
        if source is not None:
            _copy_from(source, tmp)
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
    keep_verified(dest, sha256)
    return origin
