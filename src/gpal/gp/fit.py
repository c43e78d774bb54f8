"""Fitting the hyperparameters: the paper's GPyTorch loop and the fast fit of the same objective.

:func:`train` is the ``paper`` fit: Adam on GPyTorch's exact marginal log-likelihood.
:func:`adam_fit` runs the same Adam iterations from the same defaults on the same
objective, :class:`NegativeLogLikelihood`, whose gradient is written in closed form (no
autograd graph, no GPyTorch call overhead); tests check it reproduces :func:`train`.
"""

from __future__ import annotations

import gpytorch
import torch
from torch.nn.functional import softplus
from torch.optim.adam import adam as torch_adam

from gpal.gp.linalg import TRAIN_JITTER, cholesky_with_jitter, negative_log_likelihood
from gpal.gp.model import DTYPE, MIN_NOISE, ExactGPModel

#: torch.optim.Adam defaults, which the paper's loop uses.
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8


def train(model: ExactGPModel, iterations: int, lr: float) -> None:
    """Adam on the negative exact marginal log-likelihood, in the open (GPyTorch style).

    This is the ``paper`` fit and the reference that :func:`adam_fit` reproduces.
    """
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


class NegativeLogLikelihood:
    """-log p(y | X, theta) / n of the model, and its gradient in the raw parameters.

    The same function GPyTorch's ``ExactMarginalLogLikelihood`` evaluates (negated) for
    this model (constant mean c, K = o exp(-0.5 sum_d (x_d - x'_d)^2 / l_d^2) + s I,
    with GPyTorch's softplus constraints o = sp(r_o), l = sp(r_l), s = sp(r_s) + 1e-4),
    but with the closed-form gradient dL/dK = (K^-1 - a a^T) / (2n), a = K^-1 (y - c),
    instead of an autograd graph through the Cholesky factor. It is written out by hand
    because it is cheaper than torch autograd of the same objective at every
    training-set size the trials see: ``gpal bench gradient`` measures both and writes
    the figures to results/benchmarks/gradient.md.
    """

    def __init__(self, x: torch.Tensor, y: torch.Tensor) -> None:
        self.y = y.to(DTYPE)
        self.n = int(y.shape[0])
        diff = x[:, None, :] - x[None, :, :]
        squared = (diff * diff).permute(2, 0, 1).reshape(2, -1)  # D_1, D_2 flattened
        # [1; D_1; D_2]: one matrix-vector product gives sum(M), sum(M D_1), sum(M D_2).
        self._sums = torch.cat([torch.ones(1, self.n * self.n, dtype=DTYPE), squared])
        self._noise_floor = torch.tensor([0.0, 0.0, 0.0, MIN_NOISE], dtype=DTYPE)
        self._powers = torch.tensor([1.0, 3.0, 3.0, 0.0], dtype=DTYPE)
        self._signs = torch.tensor([-1.0, 1.0, 1.0, 1.0, 1.0], dtype=DTYPE)

    def _parts(self, raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Constrained (outputscale, l1, l2, noise), the noiseless kernel matrix, Cholesky.

        Written with in-place operations: at n ~ 1000 every fresh n x n temporary costs
        about as much as the arithmetic on it (page faults of a large allocation).
        """
        values = softplus(raw[1:]).add_(self._noise_floor)
        kf = (values[1:3].pow(-2).mul_(-0.5) @ self._sums[1:]).view(self.n, self.n)
        kf.exp_().mul_(values[0])
        chol, _ = cholesky_with_jitter(kf, values[3], TRAIN_JITTER, "training covariance")
        return values, kf, chol

    def value(self, raw: torch.Tensor) -> float:
        """The loss the paper's loop minimises (GPyTorch's -mll), at ``raw``."""
        *_, chol = self._parts(raw)
        z = torch.linalg.solve_triangular(chol, (self.y - raw[0])[:, None], upper=False)
        return negative_log_likelihood(z[:, 0], float(torch.log(torch.diagonal(chol)).sum()))

    def gradient(self, raw: torch.Tensor) -> torch.Tensor:
        """d loss / d raw, in :data:`~gpal.gp.model.RAW_NAMES` order.

        With W = K^-1 - a a^T: dL/dc = -sum(a)/n, dL/do = sum(W * K_f)/(2 n o),
        dL/dl_d = sum(W * K_f * D_d)/(2 n l_d^3), dL/ds = tr(W)/(2n), each then times
        sigmoid(raw), the derivative of the softplus constraint.
        """
        values, kf, chol = self._parts(raw)
        w = torch.cholesky_inverse(chol)
        alpha = w @ (self.y - raw[0])
        w.addr_(alpha, alpha, alpha=-1.0)  # W = K^-1 - a a^T, in place
        trace_w = torch.diagonal(w).sum()
        w.mul_(kf)  # W * K_f, in place
        # Every matrix here is exactly symmetric, so either memory order flattens alike.
        flat = (w if w.is_contiguous() else w.mT).reshape(-1)
        sums = torch.cat([self._sums @ flat, trace_w[None]])
        # divide by (o, l1^3, l2^3, 1), scale by 1/(2n), chain through the softplus
        grad = sums.div_(values.pow(self._powers)).mul_(torch.sigmoid(raw[1:]))
        return torch.cat([alpha.sum()[None], grad.mul_(0.5)]).div_(self.n).mul_(self._signs)


@torch.inference_mode()
def adam_fit(
    objective: NegativeLogLikelihood, raw0: torch.Tensor, iterations: int, lr: float
) -> torch.Tensor:
    """``iterations`` steps of torch's Adam (default betas/eps) from ``raw0``.

    Adam acts element-wise, so one vector of the five raw parameters gets the update the
    paper's optimiser applies to GPyTorch's four parameter tensors. The update is
    ``torch.optim.adam.adam``, the function ``torch.optim.Adam.step`` calls on CPU (its
    single-tensor path, bit for bit), fed the closed-form gradient. Calling it without
    the ``Optimizer`` object skips that object's per-step bookkeeping, which makes a
    100-step refit slower at every n (``gpal bench gradient`` times both). Nothing here
    needs autograd, so it runs in inference mode, with less dispatch overhead per
    operation, which is what a refit at small n is made of.
    """
    raw = raw0.clone()
    exp_avg, exp_avg_sq = torch.zeros_like(raw), torch.zeros_like(raw)
    step = torch.zeros((), dtype=raw.dtype)
    beta1, beta2 = ADAM_BETAS
    for _ in range(iterations):
        torch_adam(
            [raw], [objective.gradient(raw)], [exp_avg], [exp_avg_sq], [], [step],
            foreach=False, amsgrad=False, beta1=beta1, beta2=beta2, lr=lr,
            weight_decay=0.0, eps=ADAM_EPS, maximize=False,
        )  # fmt: skip
    return raw
