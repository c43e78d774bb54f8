"""One child process, run and measured: what the benchmarks time a command with.

The CPU seconds and the peak memory are the kernel's (``os.wait4``): the process and
every descendant it waited for, so they are those of a real Snakemake job.
"""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path


class ProcessFailedError(RuntimeError):
    """The measured command exited with a non-zero status; the message ends with the end
    of its stderr."""


@dataclass(frozen=True)
class Measured:
    """What one run of a command took."""

    stderr: str
    wall_seconds: float
    cpu_seconds: float  # user + system
    peak_rss_mb: float


def run_measured(
    command: Sequence[str], cwd: Path | None = None, env: Mapping[str, str] | None = None
) -> Measured:
    """Run ``command`` (stdout discarded, stderr kept) and measure it; raise
    :class:`ProcessFailedError` naming it if it fails."""
    started = time.perf_counter()
    process = subprocess.Popen(
        list(command), cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    assert process.stderr is not None
    errors = process.stderr.read()
    process.stderr.close()
    _, status, usage = os.wait4(process.pid, 0)
    process.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - started
    if process.returncode != 0:
        raise ProcessFailedError(f"{' '.join(command)} failed: {errors.strip()[-500:]}")
    return Measured(
        stderr=errors,
        wall_seconds=wall,
        cpu_seconds=usage.ru_utime + usage.ru_stime,
        peak_rss_mb=usage.ru_maxrss / 1024.0,  # Linux reports kilobytes
    )
