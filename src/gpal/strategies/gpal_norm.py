"""GPAL norm: drive straight to the unvisited cell of most posterior sd per unit distance."""

from __future__ import annotations

from gpal.strategies.base import register
from gpal.strategies.science import JumpToTarget, SdPerDistance


@register("gpal_norm", horizons=("global",))
class DistanceNormalizedVariance(SdPerDistance, JumpToTarget):
    """a = argmax_{unvisited r} sigma(r) / ||r - p||, sigma the latent posterior sd and p
    the rover's position (Euclidean distance); ties go to the lowest cell index.

    The follow-up's distance-normalized policy. It weighs every unvisited cell, so its
    only horizon is ``global``. (The scripts scored the width of the noisy predictive
    band instead, docs/algorithm.md D16.)
    """
