"""The paper's GP model, its hyperparameters and its unconstrained ("raw") parameters.

GPyTorch ``ExactGP`` with a ``ConstantMean``, ``ScaleKernel(RBFKernel(ard_num_dims=2))``
and a ``GaussianLikelihood`` with noise >= :data:`MIN_NOISE`, in float64. A raw vector
holds the five unconstrained parameters in :data:`RAW_NAMES` order: the form in which
the fast fit optimises them.
"""

from __future__ import annotations

from dataclasses import dataclass

import gpytorch
import torch
from gpytorch.constraints import GreaterThan

DTYPE = torch.float64
MIN_NOISE = 1e-4
#: Order of the unconstrained ("raw") parameters in a raw vector.
RAW_NAMES = ("constant", "raw_outputscale", "raw_lengthscale1", "raw_lengthscale2", "raw_noise")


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
    """The model's current hyperparameters as plain floats."""
    lengthscale = model.covar_module.base_kernel.lengthscale.detach().reshape(-1)
    return Hyperparameters(
        constant=float(model.mean_module.constant.detach()),
        outputscale=float(model.covar_module.outputscale.detach()),
        lengthscale1=float(lengthscale[0]),
        lengthscale2=float(lengthscale[1]),
        noise=float(model.likelihood.noise.detach().reshape(-1)[0]),
    )


def _parameters(model: ExactGPModel) -> tuple[torch.nn.Parameter, ...]:
    """The model's raw parameters in :data:`RAW_NAMES` order."""
    kernel = model.covar_module
    return (
        model.mean_module.raw_constant,
        kernel.raw_outputscale,
        kernel.base_kernel.raw_lengthscale,
        model.likelihood.noise_covar.raw_noise,
    )


def raw_vector(model: ExactGPModel) -> torch.Tensor:
    """The model's unconstrained parameters as one vector (see :data:`RAW_NAMES`)."""
    return torch.cat([p.detach().reshape(-1) for p in _parameters(model)]).clone()


def load_raw_vector(model: ExactGPModel, raw: torch.Tensor) -> None:
    """Write a raw vector (see :data:`RAW_NAMES`) back into the model's parameters."""
    constant, outputscale, lengthscale, noise = _parameters(model)
    with torch.no_grad():
        constant.copy_(raw[0].reshape(constant.shape))
        outputscale.copy_(raw[1].reshape(outputscale.shape))
        lengthscale.copy_(raw[2:4].reshape(lengthscale.shape))
        noise.copy_(raw[4].reshape(noise.shape))


def default_raw_vector() -> torch.Tensor:
    """The raw vector of a fresh model (GPyTorch's defaults), where every paper fit starts."""
    empty = torch.zeros(1, 2, dtype=DTYPE)
    return raw_vector(new_model(empty, torch.zeros(1, dtype=DTYPE)))
