"""The fit modes and when fast mode refits the hyperparameters.

:class:`FitSettings` says how hyperparameters are (re)fitted; :func:`due_for_refit`
applies its schedule to the sample count of the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The fit modes: ``paper`` (a fresh fit at every sample, as the paper did) and ``fast``
#: (the same fit on a schedule, the exact posterior in between).
MODES = ("paper", "fast")
#: The fit mode a run takes when its settings name none, `gpal trial` and the pipeline
#: alike: ``fast``, which the calibrated rule of ``snakemake -j2 fast_vs_paper`` allows
#: (docs/fit_modes.md).
DEFAULT_MODE = "fast"
#: The floating-point precisions a fit and its posterior can run in: ``float64`` (gpal's
#: own) and ``float32`` (what the authors' scripts run, docs/algorithm.md D24), the latter in
#: paper mode only: fast mode's closed-form fit is float64 code.
PRECISIONS = ("float64", "float32")
DEFAULT_PRECISION = "float64"


@dataclass(frozen=True)
class FitSettings:
    """How hyperparameters are (re)fitted; the model itself is the same in every mode.

    ``paper`` (the reference): at every step a fresh model with GPyTorch's default
    hyperparameters, Adam (lr ``lr``) for ``iterations`` steps on GPyTorch's exact
    marginal log-likelihood (:func:`~gpal.gp.fit.train`), then the exact grid posterior.

    ``fast``: the same model, objective, initial values and optimiser, applied on a
    schedule; every step in between keeps the last hyperparameters and updates the
    posterior exactly.

    - A refit is the paper's fit itself: Adam from GPyTorch's defaults, ``iterations``
      steps at ``lr``, on the same -log p(y | X) / n. It runs through
      :func:`~gpal.gp.fit.adam_fit` / :class:`~gpal.gp.fit.NegativeLogLikelihood`
      (closed-form gradient, no autograd graph, no GPyTorch call overhead), which
      reproduces :func:`~gpal.gp.fit.train` to ~1e-9 in the raw parameters (tests check
      this); with a refit at every step, fast mode gives the paper's trace. Paper's
      hyperparameters are those of 100 Adam steps, not the likelihood's maximum (e.g.
      the parabola's output scale is still climbing), so a refit restarts from the
      defaults rather than continuing from the last values: a warm start would drift
      toward the maximum and away from what paper fits.
    - Schedule (on the sample count n of the model): refit at every n <=
      ``dense_until`` (early hyperparameters move a lot); then, after a refit at m,
      the next refit is at n = max(m + 1, ceil((1 + g(m)) m)) with
      g(m) = ``refit_growth`` * max(1, m / ``cost_knee``)^2: geometric spacing (every
      ``refit_growth`` x 100 % more data) that widens above ``cost_knee``, where a
      refit (~100 Cholesky factorisations of n x n) would otherwise dominate; the
      amortised refit cost per sample then stays bounded. The budget's last model is
      refitted too when the budget is <= ``final_refit_max``: it defines the final
      RMSE, the global-minimum error and, through e_f, the settling band of every
      convergence metric. Above that size a cold refit (100 factorisations of an n x n
      matrix) costs more than the rest of the trial's end, while the hyperparameters
      have settled, so it is skipped.
    - Between refits :meth:`~gpal.gp.posterior.GridPosterior.add` appends the sample
      exactly in O(n N) (one new row of L^{-1} and of V): the posterior is the exact GP
      posterior for the current hyperparameters; only the hyperparameters are up to a
      few samples old.
    - ``precision`` ``float32`` runs paper mode's model, training and grid posterior in
      single precision, as the authors' scripts do (D24); the default ``float64`` is
      gpal's. Only paper mode takes ``float32``.
    - ``warm_iterations`` > 0 switches to an *unvalidated* variant: every refit after
      the first continues from the last hyperparameters for that many Adam steps.
      The default 0 keeps the paper's cold fit.

    Nothing is reused across trials; every random stream, the budget, the data and
    the metrics are those of paper mode.
    """

    mode: str = "paper"  # the reference; runs take DEFAULT_MODE unless told otherwise
    iterations: int = 100
    lr: float = 0.1
    warm_iterations: int = 0
    refit_growth: float = 0.05
    dense_until: int = 100
    cost_knee: int = 300
    final_refit_max: int = 1000
    precision: str = DEFAULT_PRECISION


def precision_problem(mode: str, precision: str) -> str | None:
    """What is wrong with a fit's precision (one of :data:`PRECISIONS`, as the config
    schema checks) in fit mode ``mode``, in one phrase with its fix, or None: float32
    outside paper mode."""
    if precision != DEFAULT_PRECISION and mode != "paper":
        return (
            f"fit precision {precision} runs in fit mode paper only (fast mode's fit is "
            f"{DEFAULT_PRECISION} code): set the fit mode to paper, or the precision to "
            f"{DEFAULT_PRECISION}"
        )
    return None


def refit_interval(n_last: int, settings: FitSettings) -> int:
    """Samples after a refit at ``n_last`` until the next one (fast mode, n > dense_until).

    g(n) = refit_growth * max(1, n / cost_knee)^2 and the next refit is at
    ceil((1 + g(n_last)) n_last): geometric spacing, widening above the knee so that the
    amortised cost of a refit (each costs ~n^3) stays bounded per sample.
    """
    growth = settings.refit_growth * max(1.0, n_last / settings.cost_knee) ** 2
    return max(1, math.ceil((1.0 + growth) * n_last - 1e-9) - n_last)


def due_for_refit(
    n: int, n_at_refit: int | None, settings: FitSettings, capacity: int | None = None
) -> bool:
    """Whether the model on ``n`` samples gets new hyperparameters (else: exact update).

    ``n_at_refit`` is the sample count of the last refit (None before the first fit);
    ``capacity`` the budget, whose last model is refitted if it is <= ``final_refit_max``.
    """
    if settings.mode == "paper" or n_at_refit is None or n <= settings.dense_until:
        return True
    if capacity is not None and n >= capacity and capacity <= settings.final_refit_max:
        return True
    return n >= n_at_refit + refit_interval(n_at_refit, settings)
