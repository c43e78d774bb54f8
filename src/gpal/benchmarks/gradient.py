"""Are the fast fit's choices worth it? Its gradient against autograd, its Adam call
against ``torch.optim.Adam``.

The fast fit (:func:`gpal.gp.fit.adam_fit`) evaluates the gradient of
:class:`gpal.gp.fit.NegativeLogLikelihood` 100 times per refit and hands it to torch's
Adam update. For each training-set size the trials see, on the first n cells of a fixed
random permutation of the parabola grid (truth as targets), at GPyTorch's default raw
vector (where every fit starts), this measures in one run, one torch thread:

- ``closed_form``: :meth:`~gpal.gp.fit.NegativeLogLikelihood.gradient` in inference
  mode, as :func:`~gpal.gp.fit.adam_fit` calls it;
- ``autograd``: the same objective written out of place in torch (same kernel matrix,
  Cholesky factor and formula, the squared distances precomputed likewise) and
  differentiated by ``backward()``;
- ``baseline``: :meth:`~gpal.gp.fit.NegativeLogLikelihood.value`, one factorisation
  and solve of the same matrix: the cost no gradient can avoid, measured alongside so
  that a loaded machine shows up in every column alike;
- ``refit``: one whole fast refit, :func:`~gpal.gp.fit.adam_fit` (``torch.optim.adam.adam``
  called as a function), :data:`REFIT_ITERATIONS` steps;
- ``refit_optimizer_class``: the same refit through a ``torch.optim.Adam`` object
  (``.grad`` set, ``step()``), which gives the same bits (``refit_max_abs_diff`` must be
  0) but pays the object's per-step bookkeeping.

Each time is CPU time of this process (``time.process_time``: the machine may be shared,
and wall time would count other jobs), the median over :data:`ROUNDS` interleaved
rounds of ``torch.utils.benchmark.Timer.blocked_autorange`` medians. The two
gradients must agree to :data:`RTOL` in every entry (``max_rel_diff``) and the two
refits bit for bit; otherwise the run fails after writing its table. Writes a
Markdown table and a CSV::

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

from gpal.data.surfaces import build_surface, load_catalog
from gpal.files import write_csv, write_text
from gpal.gp.fit import NegativeLogLikelihood, adam_fit
from gpal.gp.model import DTYPE, MIN_NOISE, default_raw_vector
from gpal.gp.schedule import FitSettings
from gpal.studies.pages import markdown_table

#: The training-set sizes of the trials: dense refits, the sparse schedule, the budgets.
SIZES = (10, 25, 50, 85, 150, 221, 313)
#: Largest relative difference, entry by entry, allowed between the two gradients.
RTOL = 1e-8
SEED = 0
#: Timing per function and size, split into ROUNDS interleaved rounds.
MIN_RUN_SECONDS = 0.5
ROUNDS = 5
#: Adam steps and learning rate of one refit: the fast fit's defaults.
REFIT_ITERATIONS = FitSettings().iterations
REFIT_LR = FitSettings().lr


class GradientBenchError(ValueError):
    """The closed-form and the autograd gradient disagree, the two refits differ, or a
    size cannot be drawn."""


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


@torch.inference_mode()
def refit_with_optimizer_class(
    objective: NegativeLogLikelihood, raw0: torch.Tensor, iterations: int, lr: float
) -> torch.Tensor:
    """:func:`~gpal.gp.fit.adam_fit` written with a ``torch.optim.Adam`` object."""
    raw = raw0.clone()
    optimizer = torch.optim.Adam([raw], lr=lr)
    for _ in range(iterations):
        raw.grad = objective.gradient(raw)
        optimizer.step()
    return raw


def median_seconds(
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
    """One row of the table: the timings (microseconds for a gradient, milliseconds for a
    refit), the gradients' agreement and the refits' difference."""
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

    def refit() -> torch.Tensor:
        return adam_fit(closed, raw, REFIT_ITERATIONS, REFIT_LR)

    def refit_optimizer_class() -> torch.Tensor:
        return refit_with_optimizer_class(closed, raw, REFIT_ITERATIONS, REFIT_LR)

    reference = autograd.gradient(raw)
    rel = (closed_form() - reference).abs() / reference.abs()
    functions = {
        "closed_form_us": closed_form,
        "autograd_us": lambda: autograd.gradient(raw),
        "baseline_us": baseline,
        "refit_ms": refit,
        "refit_optimizer_class_ms": refit_optimizer_class,
    }
    seconds = median_seconds(functions, min_run_seconds)
    times = {
        name: (1e3 if name.endswith("_ms") else 1e6) * value for name, value in seconds.items()
    }
    return {
        "n": n,
        **times,
        "autograd_over_closed_form": times["autograd_us"] / times["closed_form_us"],
        "optimizer_class_over_refit": times["refit_optimizer_class_ms"] / times["refit_ms"],
        "max_rel_diff": float(rel.max()),
        "refit_max_abs_diff": float((refit() - refit_optimizer_class()).abs().max()),
    }


def markdown(table: pd.DataFrame) -> str:
    """The table with a header saying what was measured and under what load."""
    head = [
        "# The fast fit's gradient and Adam call against the library's",
        "",
        "Median CPU time of one gradient of the fast fit's objective (and of one value, the",
        f"baseline), and of one {REFIT_ITERATIONS}-step refit through `torch.optim.adam.adam`",
        "(`refit_ms`) and through a `torch.optim.Adam` object; one torch thread, parabola",
        "grid cells, GPyTorch's default raw vector. `max_rel_diff`: the two gradients'",
        f"largest relative difference (limit {RTOL:g}); `refit_max_abs_diff`: the two",
        "refits' (limit 0).",
        f"torch {torch.__version__}; load average after the run "
        + ", ".join(f"{v:.2f}" for v in os.getloadavg())
        + ".",
        "",
    ]
    shown = table.astype(object)
    for name in table.columns:
        if name.endswith(("_us", "_ms")):  # times to 0.1; ratios and differences to 3 digits
            shown[name] = [f"{v:.1f}" for v in table[name]]
    return "\n".join(head) + markdown_table(shown, floatfmt=".3g", compact=True) + "\n"


def run(
    out: Path, sizes: Sequence[int] = SIZES, min_run_seconds: float = MIN_RUN_SECONDS
) -> pd.DataFrame:
    """Measure every size; write ``out`` (Markdown) and its ``.csv`` sibling.

    Raises :class:`GradientBenchError` after writing if the gradients disagree or the
    refits differ.
    """
    table = pd.DataFrame([measure(n, min_run_seconds) for n in sizes])
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text(out, markdown(table))
    write_csv(table, out.with_suffix(".csv"))
    differing = table.loc[table["refit_max_abs_diff"] != 0, "n"].tolist()
    if differing:
        raise GradientBenchError(
            f"the refit through torch.optim.Adam differs from adam_fit at n = {differing}: "
            "adam_fit no longer calls torch's Adam update as the optimiser class does"
        )
    worst = table.loc[table["max_rel_diff"].idxmax()]
    if not worst["max_rel_diff"] <= RTOL:
        raise GradientBenchError(
            f"closed-form and autograd gradients differ by {worst['max_rel_diff']:.3g} "
            f"(relative) at n = {int(worst['n'])}, above {RTOL:g}: the closed form is wrong"
        )
    return table
