"""Exploration strategies, registered by name.

Built-in strategies are imported here; a new one is a module under this package
(or any module imported via the ``GPAL_PLUGINS`` environment variable) that uses
``@register``. Registry key == module stem == Snakemake rule suffix.
"""

from __future__ import annotations

import importlib
import os
import pkgutil

from gpal.strategies.base import (
    REGISTRY,
    Horizon,
    SciencePolicy,
    StepView,
    Strategy,
    StrategyError,
    declared_horizons,
    get_info,
    horizon_label,
    make_strategy,
    parse_horizon,
    register,
)

_INFRASTRUCTURE = {"base", "blind"}


def _discover() -> None:
    """Import every strategy module of this package, then any plugin modules named in
    ``GPAL_PLUGINS`` (comma-separated module names)."""
    for module in pkgutil.iter_modules(__path__):
        if module.name not in _INFRASTRUCTURE:
            importlib.import_module(f"{__name__}.{module.name}")
    for name in filter(None, os.environ.get("GPAL_PLUGINS", "").split(",")):
        importlib.import_module(name.strip())


_discover()

__all__ = [
    "REGISTRY",
    "Horizon",
    "SciencePolicy",
    "StepView",
    "Strategy",
    "StrategyError",
    "declared_horizons",
    "get_info",
    "horizon_label",
    "make_strategy",
    "parse_horizon",
    "register",
]
