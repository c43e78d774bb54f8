"""Stop when the leave-one-out RMSE has settled, by the metrics' own settling rule."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pandas as pd

from gpal.database.metrics import BAND_FRACTION, MIN_SETTLED
from gpal.stopping.base import TruthFreeTrace, positive, register_rule


@register_rule("loo_settle")
@dataclass(frozen=True)
class LooSettle:
    """The settling rule of the metrics, on the LOO RMSE curve so far.

    At model k (LOO RMSE e_0 .. e_k): stop once e_0 > e_k and the last ``window`` models
    all lie within ``band_fraction`` (e_0 - e_k) of e_k, i.e. once the curve up to k,
    taken as complete, would count as converged with ``min_settled = window``
    (``gpal.database.metrics.settle``; a test checks that the two agree).
    """

    band_fraction: float = BAND_FRACTION
    window: int = MIN_SETTLED
    needs: ClassVar[tuple[str, ...]] = ("loo_rmse",)

    def __post_init__(self) -> None:
        positive("loo_settle", "band_fraction", self.band_fraction)
        positive("loo_settle", "window", self.window, integer=True)

    def stop_flags(self, trace: TruthFreeTrace) -> np.ndarray:
        loo = trace["loo_rmse"]
        models = np.flatnonzero(np.isfinite(loo))
        flags = np.zeros(len(trace), dtype=bool)
        if not models.size:
            return flags
        e = loo[models]
        band = self.band_fraction * (e[0] - e)
        recent = pd.Series(e).rolling(self.window)
        highest, lowest = recent.max().to_numpy(), recent.min().to_numpy()
        flags[models] = (band > 0) & (highest - e <= band) & (e - lowest <= band)
        return flags
