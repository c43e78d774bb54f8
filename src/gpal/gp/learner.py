"""The learner: keeps the GP posterior current as samples arrive, under the chosen fit mode."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from gpal.gp.fit import NegativeLogLikelihood, adam_fit, train
from gpal.gp.model import (
    DTYPE,
    ExactGPModel,
    Hyperparameters,
    default_raw_vector,
    hyperparameters,
    load_raw_vector,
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
    """Keeps the GP posterior current as samples arrive, under the chosen fit mode."""

    def __init__(self, grid_coords: np.ndarray, capacity: int, settings: FitSettings) -> None:
        self.grid_x = torch.as_tensor(grid_coords, dtype=DTYPE)
        self.capacity = capacity
        self.settings = settings
        self.model: ExactGPModel | None = None
        self.posterior: GridPosterior | None = None
        self._n_at_refit: int | None = None
        self._default_raw = default_raw_vector()

    def _fit_paper(self, x: torch.Tensor, y: torch.Tensor) -> None:
        self.model = new_model(x, y)
        train(self.model, self.settings.iterations, self.settings.lr)

    def _fit_fast(self, x: torch.Tensor, y: torch.Tensor) -> None:
        if self.model is None:
            self.model = new_model(x, y)
        warm = self.settings.warm_iterations > 0 and self._n_at_refit is not None
        start = raw_vector(self.model) if warm else self._default_raw
        iterations = self.settings.warm_iterations if warm else self.settings.iterations
        raw = adam_fit(NegativeLogLikelihood(x, y), start, iterations, self.settings.lr)
        self.model.set_train_data(x, y, strict=False)
        load_raw_vector(self.model, raw)
        self.model.eval()

    def update(self, cells: list[int], y: np.ndarray) -> FitRecord:
        """Bring the posterior up to date with all ``cells`` observed as ``y``."""
        start = time.perf_counter()
        n = len(cells)
        refit = due_for_refit(n, self._n_at_refit, self.settings, self.capacity)
        if refit:
            x_train = self.grid_x[torch.as_tensor(cells)]
            y_train = torch.tensor(np.asarray(y, dtype=np.float64))
            if self.settings.mode == "paper":
                self._fit_paper(x_train, y_train)
            else:
                self._fit_fast(x_train, y_train)
            assert self.model is not None
            if self.posterior is None:
                self.posterior = GridPosterior(self.model, self.grid_x, self.capacity)
            else:
                self.posterior.set_model(self.model)
            self.posterior.reset(cells, y)
            self._n_at_refit = n
        else:
            assert self.posterior is not None
            self.posterior.add(cells[-1], float(y[-1]), y)
        assert self.model is not None and self.posterior is not None
        return FitRecord(
            hyperparameters=hyperparameters(self.model),
            refit=refit,
            seconds=time.perf_counter() - start,
            jitter=self.posterior.jitter,
            nll=self.posterior.neg_log_marginal_likelihood(),
        )
