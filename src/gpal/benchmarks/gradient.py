"""Is the fast fit's closed-form gradient worth its code? Timed against torch autograd.

The fast fit (:func:`gpal.gp.fit.adam_fit`) evaluates the gradient of
:class:`gpal.gp.fit.NegativeLogLikelihood` about 100 times per refit. For each
training-set size the trials see, on the first n cells of a fixed random permutation of
the parabola grid (truth as targets), at GPyTorch's default raw vector (where every fit
starts), this measures in one run, one torch thread:

- ``closed_form``: :meth:`~gpal.gp.fit.NegativeLogLikelihood.gradient` in inference
  mode, as :func:`~gpal.gp.fit.adam_fit` calls it;
- ``autograd``: the same objective written out of place in torch (same kernel matrix,
  Cholesky factor and formula, the squared distances precomputed likewise) and
  differentiated by ``backward()``;
- ``baseline``: :meth:`~gpal.gp.fit.NegativeLogLikelihood.value`, one factorisation
  and solve of the same matrix: the cost no gradient can avoid, measured alongside so
  that a loaded machine shows up in every column alike.

Each time is CPU time of this process (``time.process_time``: the machine may be shared,
and wall time would count other jobs), the median over :data:`ROUNDS` interleaved
rounds of ``torch.utils.benchmark.Timer.blocked_autorange`` medians. The two
gradients must agree to :data:`RTOL` in every entry (``max_rel_diff``); otherwise the
run fails after writing its table. Writes a Markdown table and a CSV::

    gpal bench gradient --out results/benchmarks/gradient.md [--sizes 10 25 ...]
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from torch.nn.functional import softplus
from torch.utils.benchmark import Timer

from gpal.gp.fit import NegativeLogLikelihood
from gpal.gp.model import DTYPE, MIN_NOISE, default_raw_vector
from gpal.surfaces import build_surface, load_catalog

#: The training-set sizes of the trials: dense refits, the sparse schedule, the budgets.
SIZES = (10, 25, 50, 85, 150, 221, 313)
#: Largest relative difference, entry by entry, allowed between the two gradients.
RTOL = 1e-8
SEED = 0
#: Timing per function and size, split into ROUNDS interleaved rounds.
MIN_RUN_SECONDS = 0.5
ROUNDS = 5


class GradientBenchError(ValueError):
    """The closed-form and the autograd gradient disagree, or a size cannot be drawn."""


def parabola_data(n: int, seed: int = SEED) -> tuple[torch.Tensor, torch.Tensor]:
    """Inputs and noiseless targets of n distinct parabola grid cells, drawn at random."""
    surface = build_surface(load_catalog()["parabola"])
    if not 2 <= n <= surface.size:
        raise GradientBenchError(
            f"size {n} is outside 2..{surface.size}, the parabola grid's cells: pick another"
        )
    cells = np.random.default_rng(seed).permutation(surface.size)[:n]
    x = torch.as_tensor(surface.grid.coords[cells], dtype=DTYPE)
    return x, torch.as_tensor(surface.truth[cells], dtype=DTYPE)


class AutogradObjective:
    """The negative log marginal likelihood per sample, written for autograd (out of place)."""

    def __init__(self, x: torch.Tensor, y: torch.Tensor) -> None:
        self.y = y
        self.n = int(y.shape[0])
        self.squared = (x[:, None, :] - x[None, :, :]).square()  # (n, n, 2)
        self.eye = torch.eye(self.n, dtype=DTYPE)

    def loss(self, raw: torch.Tensor) -> torch.Tensor:
        outputscale, lengthscale = softplus(raw[1]), softplus(raw[2:4])
        noise = softplus(raw[4]) + MIN_NOISE
        k = outputscale * torch.exp(-0.5 * (self.squared / lengthscale.square()).sum(-1))
        chol = torch.linalg.cholesky(k + noise * self.eye)
        z = torch.linalg.solve_triangular(chol, (self.y - raw[0])[:, None], upper=False)
        log_det = 2.0 * torch.log(torch.diagonal(chol)).sum()
        return 0.5 * (z.square().sum() + log_det + self.n * math.log(2 * math.pi)) / self.n

    def gradient(self, raw: torch.Tensor) -> torch.Tensor:
        leaf = raw.detach().clone().requires_grad_(True)
        self.loss(leaf).backward()
        assert leaf.grad is not None
        return leaf.grad


def _median_seconds(
    functions: dict[str, Callable[[], object]], min_run_seconds: float
) -> dict[str, float]:
    """Median seconds per call of each function, timed in :data:`ROUNDS` interleaved rounds
    (so that a change of load on the shared machine hits every function alike)."""
    timers = {
        name: Timer(
            stmt="function()",
            globals={"function": function},
            num_threads=1,
            timer=time.process_time,
        )
        for name, function in functions.items()
    }
    rounds: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(ROUNDS):
        for name, timer in timers.items():
            measured = timer.blocked_autorange(min_run_time=min_run_seconds / ROUNDS)
            rounds[name].append(measured.median)
    return {name: float(np.median(values)) for name, values in rounds.items()}


def measure(n: int, min_run_seconds: float = MIN_RUN_SECONDS) -> dict[str, float]:
    """One row of the table: the three timings (microseconds) and the gradients' agreement."""
    x, y = parabola_data(n)
    raw = default_raw_vector()
    closed = NegativeLogLikelihood(x, y)
    autograd = AutogradObjective(x, y)

    @torch.inference_mode()
    def closed_form() -> torch.Tensor:
        return closed.gradient(raw)

    def baseline() -> float:
        with torch.inference_mode():
            return closed.value(raw)

    reference = autograd.gradient(raw)
    rel = (closed_form() - reference).abs() / reference.abs()
    functions = {
        "closed_form_us": closed_form,
        "autograd_us": lambda: autograd.gradient(raw),
        "baseline_us": baseline,
    }
    times = {name: 1e6 * s for name, s in _median_seconds(functions, min_run_seconds).items()}
    return {
        "n": n,
        **times,
        "autograd_over_closed_form": times["autograd_us"] / times["closed_form_us"],
        "max_rel_diff": float(rel.max()),
    }


def markdown(table: pd.DataFrame) -> str:
    """The table with a header saying what was measured and under what load."""
    head = [
        "# Closed-form gradient against torch autograd",
        "",
        "Median CPU time of one gradient of the fast fit's objective (and of one value, the",
        "baseline), one torch thread, parabola grid cells, GPyTorch's default raw vector;",
        f"`max_rel_diff`: the two gradients' largest relative difference (limit {RTOL:g}).",
        f"torch {torch.__version__}; load average after the run "
        + ", ".join(f"{v:.2f}" for v in os.getloadavg())
        + ".",
        "",
    ]
    rows = ["| " + " | ".join(table.columns) + " |", "|" + "---|" * len(table.columns)]
    for record in table.to_dict(orient="records"):
        cells = [
            f"{v:.3g}"
            if name in ("max_rel_diff", "autograd_over_closed_form")
            else f"{v:.1f}"
            if isinstance(v, float)
            else str(v)
            for name, v in record.items()
        ]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(head + rows) + "\n"


def run(
    out: Path, sizes: Sequence[int] = SIZES, min_run_seconds: float = MIN_RUN_SECONDS
) -> pd.DataFrame:
    """Measure every size; write ``out`` (Markdown) and its ``.csv`` sibling.

    Raises :class:`GradientBenchError` after writing if the gradients disagree.
    """
    table = pd.DataFrame([measure(n, min_run_seconds) for n in sizes])
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(markdown(table))
    table.to_csv(out.with_suffix(".csv"), index=False)
    worst = table.loc[table["max_rel_diff"].idxmax()]
    if not worst["max_rel_diff"] <= RTOL:
        raise GradientBenchError(
            f"closed-form and autograd gradients differ by {worst['max_rel_diff']:.3g} "
            f"(relative) at n = {int(worst['n'])}, above {RTOL:g}: the closed form is wrong"
        )
    return table
