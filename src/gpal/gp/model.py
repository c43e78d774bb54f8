"""The paper's GP model, its hyperparameters and its unconstrained ("raw") parameters.

GPyTorch ``ExactGP`` with a ``ConstantMean``, ``ScaleKernel(RBFKernel(ard_num_dims=2))``
and a ``GaussianLikelihood`` with noise >= :data:`MIN_NOISE`, in float64 (or, for paper
mode's ``precision`` ``float32``, in the precision of its data). A raw vector
holds the five unconstrained parameters in :data:`RAW_NAMES` order: the form in which
the fast fit optimises them, and all that the grid posterior needs.

Fast mode never builds the model object: :func:`hyperparameters_from_raw` applies the
model's GPyTorch constraints to a raw vector, and :data:`DEFAULT_RAW` holds GPyTorch's
initial values. Building a ``ScaleKernel`` calls ``torch.broadcast_shapes``, whose first
call imports ``torch.fx.experimental.symbolic_shapes`` and SymPy, which costs a trial
process a large part of its start-up (``gpal bench startup`` measures it). Tests check
both against a model built by :func:`new_model`, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import gpytorch
import torch
from gpytorch.constraints import GreaterThan, Positive

from gpal.gp.schedule import DEFAULT_PRECISION, PRECISIONS

#: The torch dtype of each fit precision (:data:`gpal.gp.schedule.PRECISIONS`).
DTYPES = {name: getattr(torch, name) for name in PRECISIONS}
#: gpal's own precision (float64), in which fast mode and every default run compute.
DTYPE = DTYPES[DEFAULT_PRECISION]
MIN_NOISE = 1e-4
#: Order of the unconstrained ("raw") parameters in a raw vector.
RAW_NAMES = ("constant", "raw_outputscale", "raw_lengthscale1", "raw_lengthscale2", "raw_noise")
#: GPyTorch's initial raw values, where every paper fit starts: each of the model's raw
#: parameters is created as zeros (tests check this against a fresh :func:`new_model`).
DEFAULT_RAW = (0.0, 0.0, 0.0, 0.0, 0.0)
#: The model's constraints, as GPyTorch defines them, in each precision: the output
#: scale and the lengthscales positive (softplus), the noise at least MIN_NOISE.
CONSTRAINTS = {
    dtype: (Positive().to(dtype), GreaterThan(MIN_NOISE).to(dtype)) for dtype in DTYPES.values()
}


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
    """A fresh model with GPyTorch's default initial hyperparameters, in the precision of
    ``x`` (float64 or float32)."""
    likelihood = gpytorch.likelihoods.GaussianLikelihood(noise_constraint=GreaterThan(MIN_NOISE))
    # the default constraints of ScaleKernel and RBFKernel are Positive(), as CONSTRAINTS
    return ExactGPModel(x, y, likelihood).to(x.dtype)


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
    return torch.tensor(DEFAULT_RAW, dtype=DTYPE)


def constrained(raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(outputscale, lengthscale, noise) of a raw vector as the model's tensors: each raw
    part in the shape of the model's parameter, through the model's constraint, in the
    precision of ``raw``."""
    positive, noise_constraint = CONSTRAINTS[raw.dtype]
    outputscale = positive.transform(raw[1].reshape(()).clone())
    lengthscale = positive.transform(raw[2:4].reshape(1, 2).clone())
    noise = noise_constraint.transform(raw[4].reshape(1).clone())
    return outputscale, lengthscale, noise


def hyperparameters_from_raw(raw: torch.Tensor) -> Hyperparameters:
    """The hyperparameters of a model holding ``raw`` (:func:`hyperparameters` of it after
    :func:`load_raw_vector`, bit for bit), without building the model."""
    outputscale, lengthscale, noise = constrained(raw)
    return Hyperparameters(
        constant=float(raw[0]),
        outputscale=float(outputscale),
        lengthscale1=float(lengthscale[0, 0]),
        lengthscale2=float(lengthscale[0, 1]),
        noise=float(noise[0]),
    )
