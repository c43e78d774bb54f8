"""The machine a benchmark ran on: its CPU model, its cores, and a calibration figure.

Times do not carry from one machine to another, so every benchmark record names its
machine with :func:`describe`. The calibration, :func:`calibration_seconds`, is the time of the
refit's linear algebra at one size on one thread, measured at the start of a run: a
reader divides a time by it to compare it with one measured elsewhere.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from pathlib import Path

#: The calibration's matrix size: the size of a late refit in the default grid.
CALIBRATION_N = 1000
#: Timed repetitions of the calibration (after one untimed warm-up); the median is kept.
CALIBRATION_REPEATS = 5


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def busy_cpu_seconds() -> float | None:
    """CPU seconds the whole machine has been busy since boot (every state but idle and
    I/O wait, from ``/proc/stat``); None where there is no ``/proc/stat``."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    except OSError:
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = map(int, fields[:8])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def covariance_matrix(n: int, seed: int = 0):  # -> torch.Tensor
    """An n x n RBF covariance matrix (lengthscale 0.2, noise 0.01) of n uniform random
    points in the unit square, float64: the kind of matrix a refit factors."""
    import torch

    generator = torch.Generator().manual_seed(seed)
    x = torch.rand(n, 2, generator=generator, dtype=torch.float64)
    k = torch.exp(-0.5 * torch.cdist(x, x).square() / 0.2**2)
    k.diagonal().add_(1e-2)
    return k


def refit_algebra(k):  # (torch.Tensor) -> torch.Tensor
    """The LAPACK calls a refit makes at every Adam step on its covariance ``k``: the
    Cholesky factor (``cholesky_ex``), then ``cholesky_inverse``."""
    import torch

    chol, _ = torch.linalg.cholesky_ex(k)
    return torch.cholesky_inverse(chol)


def calibration_seconds(n: int = CALIBRATION_N, repeats: int = CALIBRATION_REPEATS) -> float:
    """Median wall seconds of :func:`refit_algebra` on an n x n covariance matrix in
    float64 on one thread."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        k = covariance_matrix(n)
        times = []
        for repeat in range(repeats + 1):
            started = time.perf_counter()
            refit_algebra(k)
            if repeat:  # the first call is a warm-up
                times.append(time.perf_counter() - started)
        return statistics.median(times)
    finally:
        torch.set_num_threads(threads)


def describe(calibrate: bool = False) -> dict[str, object]:
    """The machine as a record: CPU model, core count, architecture, Python; with
    ``calibrate``, also :func:`calibration_seconds` and what it times."""
    machine: dict[str, object] = {
        "cpu_model": cpu_model(),
        "cores": os.cpu_count(),
        "architecture": platform.machine(),
        "python": platform.python_version(),
    }
    if calibrate:
        machine["calibration_seconds"] = round(calibration_seconds(), 4)
        machine["calibration"] = (
            f"torch Cholesky + cholesky_inverse, n = {CALIBRATION_N}, float64, 1 thread, "
            f"median of {CALIBRATION_REPEATS}"
        )
    return machine


def machine_text(machine: dict[str, object]) -> str:
    """The machine in words, for reports: its CPU model and cores, and its calibration
    figure if the record has one."""
    text = f"{machine.get('cpu_model', 'unknown CPU')}, {machine.get('cores', '?')} cores"
    if machine.get("calibration_seconds") is not None:
        text += f" (calibration {machine['calibration_seconds']:.3g} s: {machine['calibration']})"
    return text
