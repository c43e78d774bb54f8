"""The GP model and its exact grid posterior, checked against GPyTorch itself."""

from __future__ import annotations

import gpytorch
import numpy as np
import pytest
import torch

from gpal.data.grid import Grid
from gpal.gp.fit import train
from gpal.gp.learner import Learner
from gpal.gp.model import (
    DTYPE,
    MIN_NOISE,
    default_raw_vector,
    hyperparameters,
    hyperparameters_from_raw,
    load_raw_vector,
    new_model,
    raw_vector,
)
from gpal.gp.posterior import GridPosterior
from gpal.gp.schedule import FitSettings

GRID = Grid(np.linspace(-1, 1, 6), np.linspace(-1, 1, 6))
GRID_X = torch.as_tensor(GRID.coords, dtype=DTYPE)
CELLS = [0, 7, 14, 21, 28, 35, 5, 10, 30, 17, 19, 2]  # 12 distinct cells
Y_ALL = (
    np.sin(2 * GRID.coords[:, 0]) + GRID.coords[:, 1] ** 2 + 0.05 * np.cos(7 * np.arange(GRID.size))
)
Y = Y_ALL[CELLS]


@pytest.fixture(scope="module")
def model() -> gpytorch.models.ExactGP:
    m = new_model(GRID_X[CELLS], torch.as_tensor(Y, dtype=DTYPE))
    train(m, iterations=30, lr=0.1)
    return m


@pytest.fixture(scope="module")
def posterior(model: gpytorch.models.ExactGP) -> GridPosterior:
    p = GridPosterior.of_model(model, GRID_X, capacity=len(CELLS))
    p.reset(CELLS, Y)
    assert p.jitter == 0.0  # the comparisons below assume the plain Cholesky
    return p


def _random_raw_vectors(count: int) -> list[torch.Tensor]:
    generator = torch.Generator().manual_seed(3)
    return [4 * torch.rand(5, generator=generator, dtype=DTYPE) - 2 for _ in range(count)]


def test_the_default_raw_vector_is_that_of_a_fresh_gpytorch_model() -> None:
    fresh = new_model(GRID_X[:2], torch.zeros(2, dtype=DTYPE))
    assert torch.equal(default_raw_vector(), raw_vector(fresh))


def test_hyperparameters_of_a_raw_vector_are_those_of_a_model_holding_it_bit_for_bit() -> None:
    model = new_model(GRID_X[CELLS], torch.as_tensor(Y, dtype=DTYPE))
    for raw in [default_raw_vector(), *_random_raw_vectors(50)]:
        load_raw_vector(model, raw)
        assert hyperparameters_from_raw(raw) == hyperparameters(model)


def test_the_posterior_covariances_are_the_model_kernel_s_bit_for_bit() -> None:
    model = new_model(GRID_X[CELLS], torch.as_tensor(Y, dtype=DTYPE))
    for raw in _random_raw_vectors(20):
        load_raw_vector(model, raw)
        posterior = GridPosterior(raw, GRID_X, capacity=len(CELLS))
        with torch.no_grad():
            kernel = model.covar_module
            assert torch.equal(posterior.prior_var, kernel(GRID_X, diag=True))
            for cells in ([3], CELLS[:5], CELLS):
                expected = kernel.forward(GRID_X[cells], GRID_X)
                assert torch.equal(posterior.cross_covariance(cells), expected)
        assert posterior.noise == hyperparameters(model).noise
        assert posterior.constant == hyperparameters(model).constant


def test_model_is_float64_with_noise_floor(model: gpytorch.models.ExactGP) -> None:
    assert all(p.dtype == torch.float64 for p in model.parameters())
    assert model.covar_module.base_kernel.lengthscale.shape[-1] == 2  # ARD
    noiseless = new_model(GRID_X[CELLS], torch.as_tensor(GRID.coords[CELLS, 0], dtype=DTYPE))
    train(noiseless, iterations=50, lr=0.3)
    assert hyperparameters(noiseless).noise >= MIN_NOISE


def test_posterior_equals_gpytorch_predictive(
    model: gpytorch.models.ExactGP, posterior: GridPosterior
) -> None:
    model.eval()
    with torch.no_grad():
        pred = model(GRID_X)
    np.testing.assert_allclose(posterior.mean, pred.mean.numpy(), rtol=0, atol=1e-8)
    np.testing.assert_allclose(posterior.variance, pred.variance.numpy(), rtol=0, atol=1e-8)
    assert posterior.variance.shape == (GRID.size,)
    # the posterior is not trivially the prior
    assert posterior.variance[CELLS].max() < 0.5 * posterior.prior_var.numpy().max()


def test_incremental_add_equals_reset(
    model: gpytorch.models.ExactGP, posterior: GridPosterior, monkeypatch: pytest.MonkeyPatch
) -> None:
    grown = GridPosterior.of_model(model, GRID_X, capacity=len(CELLS))
    grown.reset(CELLS[:4], Y[:4])

    def no_fallback(*args: object) -> None:
        raise AssertionError("add() fell back to reset(); the incremental path was not tested")

    monkeypatch.setattr(grown, "reset", no_fallback)
    for k in range(4, len(CELLS)):
        grown.add(CELLS[k], float(Y[k]), Y[: k + 1])
    assert grown.cells == CELLS
    np.testing.assert_allclose(grown.mean, posterior.mean, rtol=0, atol=1e-10)
    np.testing.assert_allclose(grown.variance, posterior.variance, rtol=0, atol=1e-10)
    np.testing.assert_allclose(grown.loo_residuals(), posterior.loo_residuals(), atol=1e-10)
    assert grown.neg_log_marginal_likelihood() == pytest.approx(
        posterior.neg_log_marginal_likelihood(), abs=1e-10
    )


def test_loo_residuals_equal_brute_force_refits(
    model: gpytorch.models.ExactGP, posterior: GridPosterior
) -> None:
    brute = []
    for i in range(len(CELLS)):
        keep = [j for j in range(len(CELLS)) if j != i]
        p = GridPosterior.of_model(model, GRID_X, capacity=len(CELLS))
        p.reset([CELLS[j] for j in keep], Y[keep])
        brute.append(Y[i] - p.mean[CELLS[i]])
    np.testing.assert_allclose(posterior.loo_residuals(), brute, rtol=0, atol=1e-8)
    assert np.abs(brute).max() > 1e-3  # residuals are not trivially zero


def test_nll_equals_gpytorch_exact_mll(
    model: gpytorch.models.ExactGP, posterior: GridPosterior
) -> None:
    model.train()
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(model.likelihood, model)
    x, y = model.train_inputs[0], model.train_targets
    with torch.no_grad():
        expected = -float(mll(model(x), y))
    model.eval()
    assert posterior.neg_log_marginal_likelihood() == pytest.approx(expected, abs=1e-8)


def test_training_lowers_the_nll() -> None:
    untrained = new_model(GRID_X[CELLS], torch.as_tensor(Y, dtype=DTYPE))
    before = GridPosterior.of_model(untrained, GRID_X, len(CELLS))
    before.reset(CELLS, Y)
    train(untrained, iterations=30, lr=0.1)
    after = GridPosterior.of_model(untrained, GRID_X, len(CELLS))
    after.reset(CELLS, Y)
    assert after.neg_log_marginal_likelihood() < before.neg_log_marginal_likelihood()


def test_paper_mode_is_a_fresh_model_every_step() -> None:
    settings = FitSettings(mode="paper", iterations=20)
    history = Learner(GRID.coords, len(CELLS), settings)
    history.update(CELLS[:6], Y[:6])
    history.update(CELLS[:8], Y[:8])
    late = history.update(CELLS, Y)
    fresh = Learner(GRID.coords, len(CELLS), settings).update(CELLS, Y)
    assert late.refit and fresh.refit
    assert late.hyperparameters == fresh.hyperparameters
    assert late.nll == fresh.nll


def test_fast_mode_warm_start_depends_on_history() -> None:
    """The contrast to the paper test: a warm start does carry the earlier fits."""
    settings = FitSettings(mode="fast", iterations=20, warm_iterations=20, refit_growth=0.0)
    warm = Learner(GRID.coords, len(CELLS), settings)
    warm.update(CELLS[:6], Y[:6])
    warm_record = warm.update(CELLS, Y)
    fresh = Learner(GRID.coords, len(CELLS), settings).update(CELLS, Y)
    assert warm_record.refit
    assert warm_record.hyperparameters != fresh.hyperparameters


def test_fast_mode_between_refits_is_an_exact_update() -> None:
    settings = FitSettings(
        mode="fast", iterations=20, warm_iterations=5, refit_growth=0.5, dense_until=0
    )
    learner = Learner(GRID.coords, len(CELLS), settings)
    refits = [learner.update(CELLS[:n], Y[:n]).refit for n in range(6, 10)]
    assert refits == [True, False, False, True]  # refit again once n >= 6 * 1.5
    learner = Learner(GRID.coords, len(CELLS), settings)
    for n in range(6, 9):
        record = learner.update(CELLS[:n], Y[:n])
    assert learner.raw is not None and learner.posterior is not None
    exact = GridPosterior(learner.raw, GRID_X, len(CELLS))
    exact.reset(CELLS[:8], Y[:8])
    np.testing.assert_allclose(learner.posterior.mean, exact.mean, atol=1e-10)
    np.testing.assert_allclose(learner.posterior.variance, exact.variance, atol=1e-10)
    assert record.nll == pytest.approx(exact.neg_log_marginal_likelihood(), abs=1e-10)


def test_float32_paper_mode_trains_and_predicts_as_a_float32_gpytorch_model() -> None:
    """Precision float32 (the authors' scripts' arithmetic): the learner trains GPyTorch's
    model on float32 data, as the scripts' ``.float()`` tensors, and its grid posterior
    equals that model's own prediction to float32 round-off; float64 stays float64."""
    settings = FitSettings(mode="paper", iterations=20, precision="float32")
    learner = Learner(GRID.coords, len(CELLS), settings)
    learner.update(CELLS, Y)
    assert learner.raw is not None and learner.posterior is not None
    assert learner.raw.dtype == torch.float32 and learner.posterior.v.dtype == torch.float32
    x32 = torch.tensor(GRID.coords, dtype=torch.float32)
    reference = new_model(x32[CELLS], torch.tensor(Y, dtype=torch.float32))
    assert all(p.dtype == torch.float32 for p in reference.parameters())
    train(reference, iterations=20, lr=0.1)
    assert torch.equal(learner.raw, raw_vector(reference))
    with torch.no_grad():
        predicted = reference(x32)
    assert learner.posterior.mean.dtype == np.float32
    np.testing.assert_allclose(learner.posterior.mean, predicted.mean.numpy(), atol=1e-4)
    np.testing.assert_allclose(learner.posterior.variance, predicted.variance.numpy(), atol=1e-4)
    double = Learner(GRID.coords, len(CELLS), FitSettings(mode="paper", iterations=20))
    double.update(CELLS, Y)
    assert double.raw is not None and double.raw.dtype == torch.float64
    assert double.posterior is not None and double.posterior.mean.dtype == np.float64
    # the two precisions are one model: they agree to float32's resolution of the fit
    np.testing.assert_allclose(learner.posterior.mean, double.posterior.mean, atol=1e-3)
    assert not np.array_equal(learner.posterior.mean, double.posterior.mean)


def test_a_float32_fit_outside_paper_mode_is_refused_in_one_line() -> None:
    from gpal.trial.simulate import TrialConfig, TrialConfigError

    with pytest.raises(TrialConfigError, match="runs in fit mode paper only") as error:
        TrialConfig("tiny", "gpal", "1", 0, fit=FitSettings(mode="fast", precision="float32"))
    assert "\n" not in str(error.value)
    with pytest.raises(TrialConfigError, match=r"fit.precision: 'float16' is not one of"):
        TrialConfig("tiny", "gpal", "1", 0, fit=FitSettings(mode="paper", precision="float16"))
