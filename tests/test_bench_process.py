"""gpal.benchmarks.process: a child process run and measured by the kernel's account."""

from __future__ import annotations

import sys

import pytest

from gpal.benchmarks.process import ProcessFailedError, run_measured


def test_a_run_reports_the_child_s_cpu_memory_and_stderr() -> None:
    burn = "import sys; sum(i * i for i in range(3_000_000)); print('done', file=sys.stderr)"
    measured = run_measured([sys.executable, "-c", burn])
    assert measured.stderr.strip() == "done"
    assert measured.cpu_seconds > 0.05  # the child's loop: this process computes nothing
    assert measured.wall_seconds > 0 and measured.peak_rss_mb > 1


def test_a_failing_command_raises_naming_it_and_its_stderr() -> None:
    command = [sys.executable, "-c", "import sys; sys.exit('no such input')"]
    with pytest.raises(ProcessFailedError, match=r"-c .* failed: no such input"):
        run_measured(command)
