"""How fast is the refit's linear algebra, and how much of a small refit is that algebra?

Every Adam step of a refit factors the n x n training covariance and inverts it
(:meth:`gpal.gp.fit.NegativeLogLikelihood.gradient`; the same calls as
:func:`gpal.benchmarks.machine.refit_algebra`). gpal makes these calls through torch,
whose CPU build carries Intel MKL; SciPy carries OpenBLAS. In one run, one thread each,
this measures:

- ``lapack``: at each size of :data:`LAPACK_SIZES`, the two LAPACK calls (``potrf`` and
  ``potri``) through torch and through SciPy, and which is faster. gpal uses torch.
- ``iteration``: at each size of :data:`DENSE_SIZES` (the dense phase, a refit at every
  sample), one Adam iteration of a real refit (:func:`gpal.gp.fit.adam_fit`, divided by
  its iteration count) against the two LAPACK calls alone at the same n through torch:
  the ratio says how much of an iteration is the per-operation cost of the other tensor
  operations rather than arithmetic.

Times are CPU seconds of this process (``time.process_time``), medians of interleaved
rounds (:func:`gpal.benchmarks.gradient.median_seconds`). Writes a Markdown page and
its JSON::

    gpal bench lapack --out results/benchmarks/lapack.md
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from scipy.linalg import lapack  # loaded before threadpool_limits, so that it is limited

from gpal.benchmarks.gradient import median_seconds, parabola_data
from gpal.benchmarks.machine import covariance_matrix, describe, machine_text, refit_algebra
from gpal.files import write_texts
from gpal.gp.fit import NegativeLogLikelihood, adam_fit
from gpal.gp.model import default_raw_vector
from gpal.gp.schedule import FitSettings

#: Sizes of the refits whose algebra dominates a trial's cost (late refits).
LAPACK_SIZES = (300, 600, 1100)
#: Sizes of the dense phase's refits, where each iteration's arithmetic is small.
DENSE_SIZES = (25, 50, 100)
#: The target: torch's two LAPACK calls within this factor of the fastest library's.
LAPACK_TARGET = 1.2
#: The target: a dense refit's Adam iteration within this factor of its LAPACK calls.
ITERATION_TARGET = 2.0
MIN_RUN_SECONDS = 1.0


def scipy_lapack(k: np.ndarray) -> np.ndarray:
    """The same two LAPACK calls (``dpotrf``, ``dpotri``) through SciPy."""
    chol, _ = lapack.dpotrf(k, lower=1, clean=1)
    inverse, _ = lapack.dpotri(chol, lower=1)
    return inverse


def libraries() -> dict[str, str]:
    """Which BLAS/LAPACK each library loaded (threadpoolctl's view), for the record."""
    from threadpoolctl import threadpool_info

    found = {}
    for lib in threadpool_info():
        if lib.get("user_api") == "blas":
            found[Path(lib["filepath"]).name] = f"{lib['internal_api']} {lib.get('version')}"
    found["torch"] = "MKL" if torch.backends.mkl.is_available() else "no MKL"
    return found


def lapack_row(n: int, min_run_seconds: float) -> dict[str, object]:
    """Torch against SciPy at one size: milliseconds per factor + inverse, and the ratio."""
    k = covariance_matrix(n)
    k_numpy = k.numpy().copy(order="F")
    seconds = median_seconds(
        {"torch": lambda: refit_algebra(k), "scipy": lambda: scipy_lapack(k_numpy)},
        min_run_seconds,
    )
    fastest = min(seconds, key=seconds.__getitem__)
    return {
        "n": n,
        "torch_mkl_ms": 1e3 * seconds["torch"],
        "scipy_openblas_ms": 1e3 * seconds["scipy"],
        "fastest": fastest,
        "torch_over_fastest": seconds["torch"] / seconds[fastest],
    }


def iteration_row(n: int, min_run_seconds: float) -> dict[str, object]:
    """One Adam iteration of a refit at n against its two LAPACK calls alone."""
    settings = FitSettings()
    x, y = parabola_data(n)
    objective = NegativeLogLikelihood(x, y)
    raw = default_raw_vector()
    k = covariance_matrix(n)  # the calls' cost depends on n, not on the values

    def refit() -> torch.Tensor:
        return adam_fit(objective, raw, settings.iterations, settings.lr)

    seconds = median_seconds({"refit": refit, "lapack": lambda: refit_algebra(k)}, min_run_seconds)
    iteration = seconds["refit"] / settings.iterations
    return {
        "n": n,
        "iteration_us": 1e6 * iteration,
        "lapack_us": 1e6 * seconds["lapack"],
        "iteration_over_lapack": iteration / seconds["lapack"],
    }


def run(
    out: Path,
    lapack_sizes: Sequence[int] = LAPACK_SIZES,
    dense_sizes: Sequence[int] = DENSE_SIZES,
    min_run_seconds: float = MIN_RUN_SECONDS,
) -> dict[str, object]:
    """Measure both tables on one thread; write ``out`` (Markdown) and its JSON."""
    from threadpoolctl import threadpool_limits

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with threadpool_limits(limits=1):
            lapack = [lapack_row(n, min_run_seconds) for n in lapack_sizes]
            dense = [iteration_row(n, min_run_seconds) for n in dense_sizes]
    finally:
        torch.set_num_threads(threads)
    record: dict[str, object] = {
        "machine": describe(),
        "libraries": libraries(),
        "gpal_uses": "torch",
        "lapack": lapack,
        "iteration": dense,
        "targets": {"torch_over_fastest": LAPACK_TARGET, "iteration_over_lapack": ITERATION_TARGET},
    }
    write_texts(
        {out: markdown(record), out.with_suffix(".json"): json.dumps(record, indent=1) + "\n"}
    )
    return record


def markdown(record: dict) -> str:
    """The record as a page: the two tables, the targets and the machine."""
    lapack_rows = "\n".join(
        f"| {r['n']} | {r['torch_mkl_ms']:.2f} | {r['scipy_openblas_ms']:.2f} | {r['fastest']} "
        f"| {r['torch_over_fastest']:.2f} |"
        for r in record["lapack"]
    )
    dense_rows = "\n".join(
        f"| {r['n']} | {r['iteration_us']:.0f} | {r['lapack_us']:.0f} "
        f"| {r['iteration_over_lapack']:.1f} |"
        for r in record["iteration"]
    )
    libs = ", ".join(f"{name}: {what}" for name, what in record["libraries"].items())
    return (
        "# The refit's linear algebra\n\n"
        f"{machine_text(record['machine'])}; one thread; CPU time, medians of interleaved "
        f"rounds (`gpal bench lapack`). Libraries: {libs}.\n\n"
        "## Cholesky factor + inverse (`potrf` + `potri`), torch against SciPy\n\n"
        f"gpal uses {record['gpal_uses']}. Target: within {LAPACK_TARGET}x of the fastest.\n\n"
        "| n | torch (MKL) ms | SciPy (OpenBLAS) ms | fastest | torch / fastest |\n"
        f"|---|---|---|---|---|\n{lapack_rows}\n\n"
        "## One Adam iteration of a dense-phase refit against its LAPACK calls alone\n\n"
        f"Target: an iteration within {ITERATION_TARGET}x of its two LAPACK calls.\n\n"
        "| n | iteration µs | LAPACK calls µs | iteration / LAPACK |\n"
        f"|---|---|---|---|\n{dense_rows}\n"
    )
