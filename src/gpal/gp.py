"""The Gaussian-process model of gpal and its exact posterior over the grid.

Model (ALGORITHM.md "GP model and fitting"): GPyTorch ``ExactGP`` with a
``ConstantMean``, ``ScaleKernel(RBFKernel(ard_num_dims=2))`` and a
``GaussianLikelihood`` with noise >= 1e-4, in float64 on raw coordinates and values.
Hyperparameters are fitted by maximising GPyTorch's exact marginal log-likelihood.

Every candidate and every training input is a grid cell, so the posterior needed by
the strategies and the metrics is the posterior at all N cells. :class:`GridPosterior`
holds it for fixed hyperparameters in the Cholesky form

    L L^T = K_XX + s^2 I,  V = L^{-1} K_X*,  w = L^{-1} (y - c),
    mean = c + V^T w,  var = diag(K_**) - colsum(V * V),

and can append one sample in O(n N) (one new row of L^{-1} and of V), which GPyTorch's
fantasy models cannot do for the predictive variance at N points. The covariances
themselves always come from the GPyTorch kernel; a test checks the result against
GPyTorch's own predictive distribution.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import gpytorch
import numpy as np
import torch
from gpytorch.constraints import GreaterThan

DTYPE = torch.float64
MIN_NOISE = 1e-4
#: Relative jitter schedule for a Cholesky that fails: multiples of the mean diagonal.
JITTER_STEPS = (0.0, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2)


class GPFitError(RuntimeError):
    """The covariance matrix stayed singular even with the largest jitter."""


class ExactGPModel(gpytorch.models.ExactGP):
    """Constant mean, ARD RBF kernel with an output scale: the paper's GP."""

    def __init__(
        self, x: torch.Tensor, y: torch.Tensor, likelihood: gpytorch.likelihoods.Likelihood
    ) -> None:
        super().__init__(x, y, likelihood)
        self.mean_module = gpytorch.means.ConstantMean()
        self.covar_module = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel(ard_num_dims=2))

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))


def new_model(x: torch.Tensor, y: torch.Tensor) -> ExactGPModel:
    """A fresh model with GPyTorch's default initial hyperparameters."""
    likelihood = gpytorch.likelihoods.GaussianLikelihood(noise_constraint=GreaterThan(MIN_NOISE))
    return ExactGPModel(x, y, likelihood).to(DTYPE)


@dataclass(frozen=True)
class Hyperparameters:
    """Fitted values in their natural (constrained) units."""

    constant: float
    outputscale: float
    lengthscale1: float
    lengthscale2: float
    noise: float


def hyperparameters(model: ExactGPModel) -> Hyperparameters:
    lengthscale = model.covar_module.base_kernel.lengthscale.detach().reshape(-1)
    return Hyperparameters(
        constant=float(model.mean_module.constant.detach()),
        outputscale=float(model.covar_module.outputscale.detach()),
        lengthscale1=float(lengthscale[0]),
        lengthscale2=float(lengthscale[1]),
        noise=float(model.likelihood.noise.detach().reshape(-1)[0]),
    )


def train(model: ExactGPModel, iterations: int, lr: float) -> None:
    """Adam on the negative exact marginal log-likelihood, in the open (GPyTorch style)."""
    x, y = model.train_inputs[0], model.train_targets
    model.train()
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(model.likelihood, model)
    # Exact Cholesky at every size: GPyTorch would otherwise switch to CG above 800.
    with gpytorch.settings.max_cholesky_size(10**9):
        for _ in range(iterations):
            optimizer.zero_grad()
            loss = -mll(model(x), y)
            loss.backward()
            optimizer.step()
    model.eval()


class GridPosterior:
    """Exact posterior at every grid cell for fixed hyperparameters, grown one sample at a time.

    Args:
        model: a fitted model; only its hyperparameters are read.
        grid_x: (N, 2) coordinates of every cell.
        capacity: the largest number of samples that will be added (the budget).
    """

    def __init__(self, model: ExactGPModel, grid_x: torch.Tensor, capacity: int) -> None:
        hp = hyperparameters(model)
        with torch.no_grad():
            self.k_grid = model.covar_module(grid_x).to_dense()
        self.constant = hp.constant
        self.noise = hp.noise
        self.prior_var = torch.diagonal(self.k_grid).clone()
        n_cells = grid_x.shape[0]
        self.capacity = capacity
        self.linv = torch.zeros(capacity, capacity, dtype=DTYPE)
        self.v = torch.zeros(capacity, n_cells, dtype=DTYPE)
        self.w = torch.zeros(capacity, dtype=DTYPE)
        self.cells: list[int] = []
        self.jitter = 0.0
        self._mean = torch.full((n_cells,), self.constant, dtype=DTYPE)
        self._var = self.prior_var.clone()

    @property
    def n(self) -> int:
        return len(self.cells)

    def reset(self, cells: list[int], y: np.ndarray) -> None:
        """Recompute the posterior from scratch on ``cells`` with observations ``y``."""
        n = len(cells)
        idx = torch.as_tensor(cells)
        k_xx = self.k_grid[idx][:, idx]
        scale = float(torch.mean(torch.diagonal(k_xx))) + self.noise
        eye = torch.eye(n, dtype=DTYPE)
        for step in JITTER_STEPS:
            jitter = step * scale
            chol, info = torch.linalg.cholesky_ex(k_xx + (self.noise + jitter) * eye)
            if int(info) == 0:
                break
        else:
            raise GPFitError(
                f"covariance of {n} samples is singular even with jitter {jitter:.3g}: "
                "check for duplicate inputs or a degenerate lengthscale"
            )
        self.jitter = jitter
        linv = torch.linalg.solve_triangular(chol, eye, upper=False)
        self.linv.zero_()
        self.linv[:n, :n] = linv
        self.v[:n] = linv @ self.k_grid[idx]
        resid = torch.as_tensor(np.asarray(y, dtype=np.float64)) - self.constant
        self.w[:n] = linv @ resid
        self.cells = list(cells)
        self._mean = self.constant + self.v[:n].T @ self.w[:n]
        self._var = self.prior_var - torch.sum(self.v[:n] ** 2, dim=0)

    def add(self, cell: int, y_new: float, y_all: np.ndarray) -> None:
        """Append one sample in O(n N); falls back to :meth:`reset` if it is ill-conditioned.

        ``y_all`` holds every observation including the new one (used only on fallback).
        """
        n = self.n
        idx = torch.as_tensor(self.cells)
        k = self.k_grid[idx, cell]
        linv = self.linv[:n, :n]
        ell = linv @ k
        diag = float(self.k_grid[cell, cell]) + self.noise + self.jitter
        d2 = diag - float(ell @ ell)
        if d2 <= 1e-10 * diag:
            self.reset([*self.cells, cell], y_all)
            return
        d = math.sqrt(d2)
        v_new = (self.k_grid[cell] - ell @ self.v[:n]) / d
        w_new = (y_new - self.constant - float(ell @ self.w[:n])) / d
        self.linv[n, :n] = -(ell @ linv) / d
        self.linv[n, n] = 1.0 / d
        self.v[n] = v_new
        self.w[n] = w_new
        self.cells.append(int(cell))
        self._mean = self._mean + v_new * w_new
        self._var = self._var - v_new**2

    @property
    def mean(self) -> np.ndarray:
        """Posterior mean at every cell."""
        return self._mean.numpy()

    @property
    def variance(self) -> np.ndarray:
        """Latent posterior variance at every cell (clipped at 0 against round-off)."""
        return torch.clamp(self._var, min=0.0).numpy()

    def loo_residuals(self) -> np.ndarray:
        """Leave-one-out residuals y_i - mu_{-i} = [K^-1 r]_i / [K^-1]_ii (Rasmussen 5.12)."""
        n = self.n
        linv = self.linv[:n, :n]
        alpha = linv.T @ self.w[:n]
        kinv_diag = torch.sum(linv**2, dim=0)
        return (alpha / kinv_diag).numpy()

    def neg_log_marginal_likelihood(self) -> float:
        """-log p(y | X, theta) per sample, at the posterior's hyperparameters."""
        n = self.n
        log_det_half = -float(torch.sum(torch.log(torch.diagonal(self.linv[:n, :n]))))
        quad = 0.5 * float(self.w[:n] @ self.w[:n])
        return (quad + log_det_half + 0.5 * n * math.log(2 * math.pi)) / n


@dataclass(frozen=True)
class FitSettings:
    """How hyperparameters are (re)fitted; the model itself is the same in every mode.

    ``paper``: a fresh model each step, Adam lr 0.1 x 100 iterations (the paper).
    ``fast``: warm start from the previous hyperparameters, ``warm_iterations`` Adam
    steps, and a refit only when the sample count has grown by ``refit_growth``
    since the last refit; in between, the posterior is updated exactly in O(n N).
    """

    mode: str = "paper"
    iterations: int = 100
    lr: float = 0.1
    warm_iterations: int = 20
    refit_growth: float = 0.1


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
        self._n_at_refit = 0

    def _due_for_refit(self, n: int) -> bool:
        if self.settings.mode == "paper" or self.model is None:
            return True
        return n >= self._n_at_refit * (1.0 + self.settings.refit_growth)

    def update(self, cells: list[int], y: np.ndarray) -> FitRecord:
        """Bring the posterior up to date with all ``cells`` observed as ``y``."""
        start = time.perf_counter()
        n = len(cells)
        refit = self._due_for_refit(n)
        if refit:
            x_train = self.grid_x[torch.as_tensor(cells)]
            y_train = torch.as_tensor(np.asarray(y, dtype=np.float64))
            if self.settings.mode == "paper" or self.model is None:
                self.model = new_model(x_train, y_train)
                train(self.model, self.settings.iterations, self.settings.lr)
            else:
                self.model.set_train_data(x_train, y_train, strict=False)
                train(self.model, self.settings.warm_iterations, self.settings.lr)
            self.posterior = GridPosterior(self.model, self.grid_x, self.capacity)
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
