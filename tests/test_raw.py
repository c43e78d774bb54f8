"""Raw inputs: where each comes from, and the early stop of a run that cannot get one.

`gpal obtain-raw`'s own failures are in tests/test_bad_inputs.py; here
:func:`gpal.data.raw.source_problem` and the workflow's check before any job runs: with no
mirror and an unreachable URL, `snakemake -j2` ends with one line naming the file, its
URL and `GPAL_RAW_MIRROR`, and writes nothing.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
import yaml
from workflow_runs import REPO, copy_workflow, snakemake

from gpal.data.raw import RawInputError, obtain, source_problem
from gpal.data.surfaces import load_catalog

UNREACHABLE = "http://127.0.0.1:9/{name}"  # the discard port: connection refused at once


def test_a_file_in_the_mirror_needs_no_url(tmp_path: Path) -> None:
    (tmp_path / "deep" / "er").mkdir(parents=True)
    (tmp_path / "deep" / "er" / "a.png").write_bytes(b"x")
    assert source_problem("a.png", tmp_path, None) is None


@pytest.mark.parametrize(
    ("mirror", "url", "needles"),
    [
        (None, None, ("a.png", "no mirror set", "no upstream URL", "GPAL_RAW_MIRROR=DIR")),
        ("empty", None, ("a.png", "not in the mirror", "no upstream URL", "GPAL_RAW_MIRROR")),
        ("absent", None, ("mirror", "does not exist", "GPAL_RAW_MIRROR")),
        (
            None,
            UNREACHABLE.format(name="a.png"),
            ("a.png", "http://127.0.0.1:9/a.png cannot be reached", "GPAL_RAW_MIRROR=DIR"),
        ),
    ],
)
def test_a_file_nobody_can_provide_is_one_line(
    tmp_path: Path, mirror: str | None, url: str | None, needles: tuple[str, ...]
) -> None:
    folder = {None: None, "empty": tmp_path, "absent": tmp_path / "absent"}[mirror]
    problem = source_problem("a.png", folder, url, timeout=5)
    assert problem is not None and "\n" not in problem
    for needle in needles:
        assert needle in problem, problem


@pytest.mark.pipeline
def test_run_without_mirror_or_network_stops_at_the_first_raw_input(tmp_path: Path) -> None:
    workdir = copy_workflow(tmp_path / "run")
    config = yaml.safe_load((REPO / "workflow" / "config.yaml").read_text())
    offline = {
        name: {**entry, "url": UNREACHABLE.format(name=name)}
        for name, entry in config["raw_files"].items()
    }
    (workdir / "offline.yaml").write_text(yaml.safe_dump({"raw_files": offline}))
    empty = tmp_path / "empty_mirror"
    empty.mkdir()
    result = snakemake(
        workdir,
        "-j2",
        "--config",
        "surfaces=[lunar_3km]",
        configfile="offline.yaml",
        check=False,
        mirror=empty,
        timeout=300,
    )
    assert result.returncode != 0
    assert "Traceback" not in result.stderr and "Error in rule" not in result.stderr
    last = [line for line in result.stderr.splitlines() if line.strip()][-1]
    # the raw files a lunar_3km run needs (the reference target's scripts are not among them)
    lunar = load_catalog()["lunar_3km"]
    needed = {lunar.raster_file, config["derived_dems"][lunar.dem_file]["source"]}
    first = sorted(needed)[0]
    for needle in (f"raw file {first}", UNREACHABLE.format(name=first), "GPAL_RAW_MIRROR"):
        assert needle in last, last
    assert not (workdir / "data").exists() and not (workdir / "results").exists()
    assert not any((workdir / ".snakemake" / "locks").glob("*")), "the lock must be released"


def test_a_verified_file_survives_its_deletion_and_a_corrupt_mirror(tmp_path: Path) -> None:
    """Snakemake deletes a job's output before rerunning it; a rerun of `obtain-raw` from a
    mirror whose copy is corrupt still restores the file verified before, bit for bit."""
    published = b"the published raster\n" * 100
    digest = hashlib.sha256(published).hexdigest()
    good, corrupt = tmp_path / "good", tmp_path / "corrupt"
    good.mkdir()
    corrupt.mkdir()
    (good / "a.tif").write_bytes(published)
    (corrupt / "a.tif").write_bytes(b"not the published raster")
    dest = tmp_path / "data" / "raw" / "a.tif"
    obtain("a.tif", digest, dest, mirror=good)
    dest.unlink()  # as Snakemake does before a forced rerun
    obtain("a.tif", digest, dest, mirror=corrupt)
    assert dest.read_bytes() == published
    dest.unlink()
    obtain("a.tif", digest, dest, mirror=tmp_path / "no_such_mirror")
    assert dest.read_bytes() == published
    assert sorted(p.name for p in dest.parent.iterdir()) == ["a.tif"]


def test_a_raw_file_changed_in_place_cannot_reach_its_verified_copy(tmp_path: Path) -> None:
    """data/raw/X truncated in place: the kept copy is untouched (not a hard link of the
    same bytes), and the next `obtain` restores the file from it, with no mirror."""
    published = b"the published raster\n" * 100
    digest = hashlib.sha256(published).hexdigest()
    (tmp_path / "mirror").mkdir()
    (tmp_path / "mirror" / "a.tif").write_bytes(published)
    dest = tmp_path / "data" / "raw" / "a.tif"
    obtain("a.tif", digest, dest, mirror=tmp_path / "mirror")
    with open(dest, "r+b") as handle:  # in place: the same inode
        handle.truncate(10)
    (tmp_path / "mirror" / "a.tif").unlink()
    obtain("a.tif", digest, dest, mirror=tmp_path / "mirror")
    assert dest.read_bytes() == published


def test_an_unreadable_mirror_file_is_named_not_the_destination(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A mirror copy the process cannot read (mode 000 for a user; opening it is made to
    fail here, since root reads any file): one line naming that file, not the
    destination, and the fix; nothing written."""
    import builtins
    import errno

    mirror_file = tmp_path / "mirror" / "a.tif"
    mirror_file.parent.mkdir()
    mirror_file.write_bytes(b"x")
    real_open = builtins.open

    def refusing_open(file, *args, **kwargs):
        if Path(file) == mirror_file:
            raise PermissionError(errno.EACCES, "Permission denied", str(file))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", refusing_open)
    dest = tmp_path / "data" / "raw" / "a.tif"
    with pytest.raises(RawInputError) as failure:
        obtain("a.tif", "0" * 64, dest, mirror=tmp_path / "mirror")
    message = str(failure.value)
    assert message == (
        f"raw file {mirror_file} cannot be read (Permission denied): make it readable or "
        "remove it from the mirror"
    )
    assert not dest.exists() and list(dest.parent.iterdir()) == []
