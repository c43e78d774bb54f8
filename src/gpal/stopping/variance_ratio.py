"""Stop when no cell is much in doubt: the largest posterior variance against the prior's."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from gpal.stopping.base import TruthFreeTrace, held, positive, register_rule


@register_rule("variance_ratio")
@dataclass(frozen=True)
class VarianceRatio:
    """Stop once the largest posterior variance on the grid, relative to the fitted output
    scale (the prior variance, so the ratio lies in [0, 1]), has stayed below
    ``threshold`` for ``window`` consecutive models."""

    threshold: float = 0.05
    window: int = 1
    needs: ClassVar[tuple[str, ...]] = ("var_max", "outputscale")

    def __post_init__(self) -> None:
        positive("variance_ratio", "threshold", self.threshold)
        positive("variance_ratio", "window", self.window, integer=True)

    def stop_flags(self, trace: TruthFreeTrace) -> np.ndarray:
        ratio = trace["var_max"] / trace["outputscale"]
        return held(ratio < self.threshold, self.window)
