"""Stop when the map has stopped moving: small changes of the posterior mean, held."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pandas as pd

from gpal.stopping.base import TruthFreeTrace, held, positive, register_rule


@register_rule("mean_change")
@dataclass(frozen=True)
class MeanChange:
    """Stop once the RMS change of the posterior mean since the previous model, relative
    to the standard deviation of the observations so far, has stayed below ``threshold``
    for ``window`` consecutive models (the relative form makes one threshold fit fields
    of any unit)."""

    threshold: float = 0.01
    window: int = 5
    needs: ClassVar[tuple[str, ...]] = ("mean_change", "y_obs")

    def __post_init__(self) -> None:
        positive("mean_change", "threshold", self.threshold)
        positive("mean_change", "window", self.window, integer=True)

    def stop_flags(self, trace: TruthFreeTrace) -> np.ndarray:
        spread = pd.Series(trace["y_obs"]).expanding().std(ddof=0).to_numpy()
        change = trace["mean_change"]
        relative = np.full(len(trace), np.nan)
        np.divide(change, spread, out=relative, where=spread > 0)
        return held(relative < self.threshold, self.window)
