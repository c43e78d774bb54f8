"""An interrupted `gpal report` (issue "trust"): SIGINT or SIGTERM while its outputs are
being written stops it with one line (exit status 128 + the signal's number, no
traceback) and leaves the previous report whole: the page, table, headline and facts
are written as one set, all new or all old, and no temporary file is left.

The interruption is placed between two writes by wrapping ``Path.write_text`` (what
every writer of gpal calls): in this process by raising there, and in a real `gpal
report` process by pausing there until the test sends the signal.
"""

from __future__ import annotations

import pathlib
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from workflow_runs import gpal_in_process

#: What each output holds before the interrupted run: none of it is a report.
PREVIOUS = "the previous report's file\n"
OUTPUTS = ("r.md", "r.csv", "r_headline.txt", "r.html", "facts.json")

#: Runs `gpal report` (argv), pausing at the second ``Path.write_text`` until killed.
PAUSED_REPORT = """
import pathlib, sys, time
from gpal.cli import main
original, calls = pathlib.Path.write_text, []
def paused(self, *args, **kwargs):
    calls.append(self)
    if len(calls) == 2:
        print("between two writes", flush=True)
        time.sleep(300)
    return original(self, *args, **kwargs)
pathlib.Path.write_text = paused
main(sys.argv[1:])
"""


def _report_args(database: Path, folder: Path) -> list[str]:
    out = {name: str(folder / name) for name in OUTPUTS}
    return [
        "report", "--database", str(database), "--no-figures", "--out", out["r.md"],
        "--csv", out["r.csv"], "--headline", out["r_headline.txt"], "--html", out["r.html"],
        "--facts", out["facts.json"],
    ]  # fmt: skip


def _previous_report(folder: Path) -> dict[str, str]:
    """``folder`` holding the previous report's outputs; what it holds."""
    folder.mkdir()
    for name in OUTPUTS:
        (folder / name).write_text(PREVIOUS)
    return {name: PREVIOUS for name in OUTPUTS}


def _contents(folder: Path) -> dict[str, str]:
    """Every file in ``folder`` (hidden temporary files included) and its text."""
    return {path.name: path.read_text() for path in folder.iterdir()}


def test_an_interrupted_report_keeps_the_previous_set_whole(
    parabola_database: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = tmp_path / "results"
    before = _previous_report(folder)
    original, calls = pathlib.Path.write_text, []

    def interrupted(self: Path, *args: object, **kwargs: object) -> int:
        calls.append(self)
        if len(calls) == 2:  # after the first output's text is written
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(pathlib.Path, "write_text", interrupted)
    try:
        result = gpal_in_process(*_report_args(parabola_database, folder), cwd=tmp_path)
    except KeyboardInterrupt:
        pytest.fail("KeyboardInterrupt escaped `gpal report`: a traceback, not one line")
    finally:
        monkeypatch.undo()
    assert len(calls) == 2
    assert result.returncode == 130
    assert result.stderr.splitlines() == [
        "gpal: interrupted by SIGINT: `gpal report` stopped before it finished; no file is "
        "left half-written: rerun it"
    ]
    assert _contents(folder) == before


def test_an_uninterrupted_report_replaces_the_whole_set(
    parabola_database: Path, tmp_path: Path
) -> None:
    folder = tmp_path / "results"
    _previous_report(folder)
    result = gpal_in_process(*_report_args(parabola_database, folder), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    written = _contents(folder)
    assert set(written) == set(OUTPUTS)
    assert PREVIOUS not in written.values()


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_a_signal_during_the_report_is_one_line_and_keeps_the_previous_set(
    stop: signal.Signals, parabola_database: Path, tmp_path: Path
) -> None:
    folder = tmp_path / "results"
    before = _previous_report(folder)
    command = [sys.executable, "-c", PAUSED_REPORT, *_report_args(parabola_database, folder)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline() == "between two writes\n"
    proc.send_signal(stop)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + stop, stderr
    assert stderr.splitlines() == [
        f"gpal: interrupted by {stop.name}: `gpal report` stopped before it finished; no "
        "file is left half-written: rerun it"
    ]
    assert _contents(folder) == before
