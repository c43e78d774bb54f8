"""The Gaussian-process model of gpal, its fit and its exact posterior over the grid.

Model (docs/algorithm.md "Model and fitting"): GPyTorch ``ExactGP`` with a
``ConstantMean``, ``ScaleKernel(RBFKernel(ard_num_dims=2))`` and a
``GaussianLikelihood`` with noise >= 1e-4, in float64 on raw coordinates and values.
Hyperparameters are fitted by maximising GPyTorch's exact marginal log-likelihood.

One module per job:

- :mod:`gpal.gp.model`: the model, its hyperparameters and its raw parameter vectors;
- :mod:`gpal.gp.linalg`: the Cholesky factorisation with a jitter schedule and the
  negative log marginal likelihood from a factor, shared by the fit and the posterior;
- :mod:`gpal.gp.fit`: the paper's GPyTorch fit (:func:`~gpal.gp.fit.train`) and the fast
  fit of the same objective (:class:`~gpal.gp.fit.NegativeLogLikelihood`,
  :func:`~gpal.gp.fit.adam_fit`);
- :mod:`gpal.gp.schedule`: the fit modes (:class:`~gpal.gp.schedule.FitSettings`) and
  when fast mode refits;
- :mod:`gpal.gp.posterior`: the exact posterior at every grid cell
  (:class:`~gpal.gp.posterior.GridPosterior`);
- :mod:`gpal.gp.learner`: the :class:`~gpal.gp.learner.Learner` that keeps the posterior
  current as samples arrive, under the chosen fit mode.
"""
