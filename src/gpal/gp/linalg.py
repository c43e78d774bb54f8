"""Gaussian linear algebra shared by the fit and the posterior.

:func:`cholesky_with_jitter` factors K + s I, retrying with diagonal jitter on the
schedule it is given: the fit follows GPyTorch's absolute training rule
(:data:`TRAIN_JITTER`), the grid posterior a relative one (:data:`POSTERIOR_JITTER`).
:func:`negative_log_likelihood` is -log p(y | X, theta) / n from such a factor.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Protocol

import torch


class GPFitError(ValueError):
    """The covariance matrix stayed singular even with the largest jitter.

    A ValueError like every gpal input error: the data (duplicate inputs, a degenerate
    lengthscale) cannot be modelled, so the CLI reports it as one line."""


class JitterSchedule(Protocol):
    def attempts(
        self, k: torch.Tensor, noise: float | torch.Tensor
    ) -> Iterator[tuple[torch.Tensor, float]]:
        """The matrices to factor in turn, each with the jitter it adds to K + s I."""
        ...


@dataclass(frozen=True)
class AbsoluteJitter:
    """K + s I, then each of ``steps`` on its diagonal (GPyTorch's ``psd_safe_cholesky``).

    Like GPyTorch, it works on one copy in place: each retry adds the difference to the
    previous jitter.
    """

    steps: tuple[float, ...]

    def attempts(
        self, k: torch.Tensor, noise: float | torch.Tensor
    ) -> Iterator[tuple[torch.Tensor, float]]:
        matrix = k.clone()
        matrix.diagonal().add_(noise)
        yield matrix, 0.0
        added = 0.0
        for jitter in self.steps:
            matrix.diagonal().add_(jitter - added)
            added = jitter
            yield matrix, jitter


@dataclass(frozen=True)
class RelativeJitter:
    """K + (s + j) I with j = step x (mean(diag K) + s) for each of ``steps``, each on a
    fresh copy of K: a jitter in proportion to the matrix, whatever its units."""

    steps: tuple[float, ...]

    def attempts(
        self, k: torch.Tensor, noise: float | torch.Tensor
    ) -> Iterator[tuple[torch.Tensor, float]]:
        scale = float(torch.mean(torch.diagonal(k))) + noise
        for step in self.steps:
            jitter = step * scale
            matrix = k.clone()
            matrix.diagonal().add_(noise + jitter)
            yield matrix, jitter


#: GPyTorch's own retry rule during training (float64): absolute jitter 1e-8, 1e-7,
#: 1e-6 added to the diagonal, then an error.
TRAIN_JITTER = AbsoluteJitter((1e-8, 1e-7, 1e-6))
#: The grid posterior's rule: multiples of the mean diagonal (0 is the plain attempt).
POSTERIOR_JITTER = RelativeJitter((0.0, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2))


def cholesky_with_jitter(
    k: torch.Tensor,
    noise: float | torch.Tensor,
    schedule: JitterSchedule,
    what: str = "covariance",
) -> tuple[torch.Tensor, float]:
    """The lower Cholesky factor of K + s I (``k`` = K, ``noise`` = s) and the jitter it needed.

    Tries the matrices of ``schedule`` in order; raises :class:`GPFitError` (naming
    ``what``) if none of them has a factor. ``k`` itself is left unchanged.
    """
    jitter = 0.0
    for matrix, jitter in schedule.attempts(k, noise):
        chol, info = torch.linalg.cholesky_ex(matrix)
        if int(info) == 0:
            return chol, jitter
    raise GPFitError(
        f"{what} of {k.shape[0]} samples is singular even with jitter {jitter:.3g}: "
        "check for duplicate inputs or a degenerate lengthscale"
    )


def negative_log_likelihood(whitened: torch.Tensor, half_log_det: float) -> float:
    """-log N(y | c, K) / n from w = L^{-1} (y - c) and 0.5 log det K = sum(log diag L)."""
    n = int(whitened.shape[0])
    quad = 0.5 * float(whitened @ whitened)
    return (quad + half_log_det + 0.5 * n * math.log(2 * math.pi)) / n
