"""The learner: keeps the GP posterior current as samples arrive, under the chosen fit mode."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from gpal.gp.fit import NegativeLogLikelihood, adam_fit, train
from gpal.gp.model import (
    DTYPES,
    Hyperparameters,
    default_raw_vector,
    hyperparameters_from_raw,
    new_model,
    raw_vector,
)
from gpal.gp.posterior import GridPosterior
from gpal.gp.schedule import FitSettings, due_for_refit


@dataclass(frozen=True)
class FitRecord:
    """What one model update did, for the trace."""

    hyperparameters: Hyperparameters
    refit: bool
    seconds: float
    jitter: float
    nll: float


class Learner:
    """Keeps the GP posterior current as samples arrive, under the chosen fit mode.

    ``raw`` is the raw vector (:data:`gpal.gp.model.RAW_NAMES`) of the current
    hyperparameters. Paper mode trains a GPyTorch model at every sample and reads it
    from the model; fast mode fits the raw vector itself and builds no model. Everything
    runs in the precision of ``settings.precision`` (float64 unless set to float32).
    """

    def __init__(self, grid_coords: np.ndarray, capacity: int, settings: FitSettings) -> None:
        self.grid_x = torch.as_tensor(grid_coords, dtype=DTYPES[settings.precision])
        self.capacity = capacity
        self.settings = settings
        self.raw: torch.Tensor | None = None
        self._hyperparameters: Hyperparameters | None = None  # of raw, read once per refit
        self.posterior: GridPosterior | None = None
        self._n_at_refit: int | None = None

    def _fit_paper(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        model = new_model(x, y)
        train(model, self.settings.iterations, self.settings.lr)
        return raw_vector(model)

    def _fit_fast(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        warm = self.settings.warm_iterations > 0 and self.raw is not None
        start = self.raw if warm else default_raw_vector()
        assert start is not None
        iterations = self.settings.warm_iterations if warm else self.settings.iterations
        return adam_fit(NegativeLogLikelihood(x, y), start, iterations, self.settings.lr)

    def update(self, cells: list[int], y: np.ndarray) -> FitRecord:
        """Bring the posterior up to date with all ``cells`` observed as ``y``."""
        start = time.perf_counter()
        n = len(cells)
        refit = due_for_refit(n, self._n_at_refit, self.settings, self.capacity)
        if refit:
            x_train = self.grid_x[torch.as_tensor(cells)]
            y_train = torch.tensor(np.asarray(y, dtype=np.float64), dtype=self.grid_x.dtype)
            fit = self._fit_paper if self.settings.mode == "paper" else self._fit_fast
            self.raw = fit(x_train, y_train)
            self._hyperparameters = hyperparameters_from_raw(self.raw)
            if self.posterior is None:
                self.posterior = GridPosterior(self.raw, self.grid_x, self.capacity)
            else:
                self.posterior.set_raw(self.raw)
            self.posterior.reset(cells, y)
            self._n_at_refit = n
        else:
            assert self.posterior is not None
            self.posterior.add(cells[-1], float(y[-1]), y)
        assert self._hyperparameters is not None and self.posterior is not None
        return FitRecord(
            hyperparameters=self._hyperparameters,
            refit=refit,
            seconds=time.perf_counter() - start,
            jitter=self.posterior.jitter,
            nll=self.posterior.neg_log_marginal_likelihood(),
        )
