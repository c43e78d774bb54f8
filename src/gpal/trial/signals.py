"""Truth-free signals of a trial, recorded per model update for stopping rules.

Each compares the model with what came before it, using only what the rover measured:

- ``mean_change``: the RMS change of the posterior mean over the valid cells since the
  previous model (the map stopped moving?);
- ``hp_change``: at a refit, the largest relative change ``|new / old - 1|`` of the
  output scale, the two lengthscales and the noise since the previous refit (the
  constant mean has no scale of its own and is left out);
- ``nlpd_ahead``: the negative log predictive density of a new observation under the
  model *before* the observation was added, ``-log N(y; mu(x), var(x) + noise)``
  (a one-step-ahead check of the model's calibration).

None is defined at the first model (nothing to compare with). Computing them only reads
the posterior; it draws no random number and changes neither the model nor the refits.
"""

from __future__ import annotations

import math

import numpy as np

from gpal.gp.learner import FitRecord
from gpal.gp.model import Hyperparameters
from gpal.gp.posterior import GridPosterior

#: The hyperparameters ``hp_change`` compares: those with a scale (all are positive).
SCALE_HYPERPARAMETERS = ("outputscale", "lengthscale1", "lengthscale2", "noise")


def predictive_nlpd(mean: float, variance: float, noise: float, y: float) -> float:
    """-log N(y; mean, variance + noise): the density of a noisy observation."""
    total = variance + noise
    return 0.5 * (math.log(2 * math.pi * total) + (y - mean) ** 2 / total)


def relative_change(new: Hyperparameters, old: Hyperparameters) -> float:
    """The largest ``|new / old - 1|`` over :data:`SCALE_HYPERPARAMETERS`."""
    return max(abs(getattr(new, k) / getattr(old, k) - 1.0) for k in SCALE_HYPERPARAMETERS)


class SignalTracker:
    """Remembers what the signals compare with: the previous model's map and the
    hyperparameters of the last refit. Call :meth:`before_update` with the new sample,
    then :meth:`after_update` with the updated posterior."""

    def __init__(self, valid: np.ndarray) -> None:
        self.valid = valid
        self._previous_mean: np.ndarray | None = None
        self._refit_hp: Hyperparameters | None = None
        self._nlpd: float | None = None

    def before_update(self, posterior: GridPosterior | None, cell: int, y: float) -> None:
        """Score the new observation ``y`` at ``cell`` under the model before it (if any)."""
        self._nlpd = None
        if posterior is not None:
            mean, variance = float(posterior.mean[cell]), float(posterior.variance[cell])
            self._nlpd = predictive_nlpd(mean, variance, posterior.noise, y)

    def after_update(self, posterior: GridPosterior, record: FitRecord) -> dict[str, float | None]:
        """The signal columns of the row of this model update."""
        mean = posterior.mean[self.valid]
        change = None
        if self._previous_mean is not None:
            change = float(np.sqrt(np.mean((mean - self._previous_mean) ** 2)))
        self._previous_mean = mean  # boolean indexing made a copy
        hp_change = None
        if record.refit:
            if self._refit_hp is not None:
                hp_change = relative_change(record.hyperparameters, self._refit_hp)
            self._refit_hp = record.hyperparameters
        return {"mean_change": change, "hp_change": hp_change, "nlpd_ahead": self._nlpd}
