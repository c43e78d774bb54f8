"""Exploration strategies, registered by name.

Every strategy module of this package is imported here; each uses ``@register``
(registry key == module stem == Snakemake rule suffix). A strategy outside gpal is a
plugin file (:func:`load_plugin`, ``gpal trial --plugin FILE``).
"""

from __future__ import annotations

from gpal.discovery import import_modules
from gpal.strategies.base import (
    REGISTRY,
    Horizon,
    StepView,
    Strategy,
    StrategyError,
    declared_configs,
    declared_horizons,
    get_info,
    make_strategy,
    parse_horizon,
    register,
)
from gpal.strategies.plugins import load_plugin
from gpal.strategies.science import (
    JumpToTarget,
    SciencePolicy,
    SdPerDistance,
    StepTowardTarget,
    Variance,
)

#: Modules of this package that hold building blocks, not strategies.
_INFRASTRUCTURE = {"base", "blind", "horizons", "plugins", "science"}


import_modules(__name__, __path__, skip=_INFRASTRUCTURE)  # each registers itself

__all__ = [
    "REGISTRY",
    "Horizon",
    "JumpToTarget",
    "SciencePolicy",
    "SdPerDistance",
    "StepTowardTarget",
    "StepView",
    "Strategy",
    "StrategyError",
    "Variance",
    "declared_configs",
    "declared_horizons",
    "get_info",
    "load_plugin",
    "make_strategy",
    "parse_horizon",
    "register",
]
