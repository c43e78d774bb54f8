"""The exact GP posterior at every grid cell, grown one sample at a time.

Every candidate and every training input is a grid cell, so the posterior needed by
the strategies and the metrics is the posterior at all N cells. :class:`GridPosterior`
holds it for fixed hyperparameters in the Cholesky form

    L L^T = K_XX + s^2 I,  V = L^{-1} K_X*,  w = L^{-1} (y - c),
    mean = c + V^T w,  var = diag(K_**) - colsum(V * V),

and can append one sample in O(n N) (one new row of L^{-1} and of V), which GPyTorch's
fantasy models cannot do for the predictive variance at N points. The covariances
themselves always come from GPyTorch's ``RBFKernel`` (only the n rows K_X* are
evaluated, never the N x N grid matrix), times the output scale as ``ScaleKernel``
multiplies it; the hyperparameters come as a raw vector (:mod:`gpal.gp.model`), so that
no model object is needed. Tests check the result against GPyTorch's own predictive
distribution, and the covariances against the model's kernel bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from gpytorch.kernels import RBFKernel

from gpal.gp.linalg import POSTERIOR_JITTER, cholesky_with_jitter, negative_log_likelihood
from gpal.gp.model import ExactGPModel, constrained, raw_vector


class GridPosterior:
    """Exact posterior at every grid cell for fixed hyperparameters, grown one sample at a time.

    Besides L^{-1}, V and w it keeps a = K^{-1} (y - c) and diag(K^{-1}) up to date, so
    leave-one-out residuals cost O(n) per step instead of O(n^2).

    Args:
        raw: the hyperparameters as a raw vector (:data:`gpal.gp.model.RAW_NAMES`).
        grid_x: (N, 2) coordinates of every cell; their dtype (float64, or float32 for
            paper mode's ``precision`` ``float32``) is the precision of every computation.
        capacity: the largest number of samples that will be added (the budget).
    """

    def __init__(self, raw: torch.Tensor, grid_x: torch.Tensor, capacity: int) -> None:
        n_cells = grid_x.shape[0]
        self.grid_x = grid_x
        self.dtype = dtype = grid_x.dtype
        self.capacity = capacity
        self.linv = torch.zeros(capacity, capacity, dtype=dtype)
        self.v = torch.zeros(capacity, n_cells, dtype=dtype)
        self.w = torch.zeros(capacity, dtype=dtype)
        self.alpha = torch.zeros(capacity, dtype=dtype)
        self.kinv_diag = torch.zeros(capacity, dtype=dtype)
        self._idx = torch.zeros(capacity, dtype=torch.long)
        self.kernel = RBFKernel(ard_num_dims=2).to(dtype)
        self.set_raw(raw)

    @classmethod
    def of_model(cls, model: ExactGPModel, grid_x: torch.Tensor, capacity: int) -> GridPosterior:
        """The posterior at the hyperparameters of a GPyTorch model."""
        return cls(raw_vector(model), grid_x, capacity)

    def set_raw(self, raw: torch.Tensor) -> None:
        """Take the hyperparameters of the raw vector ``raw`` and forget every sample.

        The buffers are kept, so a refit does not reallocate (capacity x N) memory.
        """
        raw = raw.to(self.dtype)
        outputscale, _, noise = constrained(raw)
        with torch.no_grad():
            self.kernel.raw_lengthscale.copy_(raw[2:4].reshape(1, 2))
        self.outputscale = outputscale
        self.constant = float(raw[0])
        self.noise = float(noise[0])
        with torch.no_grad():
            # ScaleKernel's diagonal: the RBF's (exactly 1 at every cell) times the scale
            diagonal = self.kernel.forward(self.grid_x, self.grid_x, diag=True)
            self.prior_var = diagonal * outputscale.unsqueeze(-1)
        self.cells: list[int] = []
        self.jitter = 0.0
        self._mean = torch.full((self.grid_x.shape[0],), self.constant, dtype=self.dtype)
        self._var = self.prior_var.clone()

    @property
    def n(self) -> int:
        return len(self.cells)

    def cross_covariance(self, cells: list[int] | torch.Tensor) -> torch.Tensor:
        """K(x_cells, every cell): (len(cells), N), as the model's ScaleKernel computes it
        (its ``forward``: the RBF kernel's, times the output scale viewed as 1 x 1)."""
        with torch.no_grad():
            rbf = self.kernel.forward(self.grid_x[cells], self.grid_x)
            return rbf.mul(self.outputscale.view(1, 1))

    def reset(self, cells: list[int], y: np.ndarray) -> None:
        """Recompute the posterior from scratch on ``cells`` with observations ``y``."""
        n = len(cells)
        idx = torch.as_tensor(cells)
        k_xg = self.cross_covariance(idx)
        chol, self.jitter = cholesky_with_jitter(k_xg[:, idx], self.noise, POSTERIOR_JITTER)
        eye = torch.eye(n, dtype=self.dtype)
        linv = torch.linalg.solve_triangular(chol, eye, upper=False)
        resid = torch.tensor(np.asarray(y, dtype=np.float64), dtype=self.dtype) - self.constant
        self.linv[:n, :n] = linv
        self.linv[:n, n:] = 0.0  # L^{-1} is lower triangular: later appends read this block
        self._idx[:n] = idx
        self.v[:n] = torch.linalg.solve_triangular(chol, k_xg, upper=False)
        self.w[:n] = linv @ resid
        self.alpha[:n] = linv.T @ self.w[:n]
        self.kinv_diag[:n] = torch.sum(linv**2, dim=0)
        self.cells = [int(c) for c in cells]
        self._mean = self.constant + self.v[:n].T @ self.w[:n]
        self._var = self.prior_var - torch.sum(self.v[:n] ** 2, dim=0)

    def add(self, cell: int, y_new: float, y_all: np.ndarray) -> None:
        """Append one sample in O(n N); falls back to :meth:`reset` if it is ill-conditioned.

        ``y_all`` holds every observation including the new one (used only on fallback).
        """
        n = self.n
        if n == self.capacity:
            raise ValueError(f"posterior is full: capacity {self.capacity} samples")
        row = self.cross_covariance([int(cell)])[0]
        k = row[self._idx[:n]]
        linv = self.linv[:n, :n]
        ell = linv @ k
        diag = float(row[cell]) + self.noise + self.jitter
        d2 = diag - float(ell @ ell)
        if d2 <= 1e-10 * diag:
            self.reset([*self.cells, cell], y_all)
            return
        d = math.sqrt(d2)
        v_new = (row - ell @ self.v[:n]) / d
        w_new = (y_new - self.constant - float(ell @ self.w[:n])) / d
        new_row = -(ell @ linv) / d  # row n of L^{-1}, columns < n
        self.linv[n, :n] = new_row
        self.linv[n, n] = 1.0 / d
        self.linv[n, n + 1 :] = 0.0
        self._idx[n] = int(cell)
        self.v[n] = v_new
        self.w[n] = w_new
        # K^{-1} = L^{-T} L^{-1} gains the outer product of the new row of L^{-1}.
        self.alpha[:n] += new_row * w_new
        self.alpha[n] = w_new / d
        self.kinv_diag[:n] += new_row**2
        self.kinv_diag[n] = 1.0 / d2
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
        return (self.alpha[:n] / self.kinv_diag[:n]).numpy()

    def neg_log_marginal_likelihood(self) -> float:
        """-log p(y | X, theta) per sample, at the posterior's hyperparameters."""
        n = self.n
        half_log_det = -float(torch.sum(torch.log(torch.diagonal(self.linv[:n, :n]))))
        return negative_log_likelihood(self.w[:n], half_log_det)
