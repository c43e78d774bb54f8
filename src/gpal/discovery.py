"""Registries that fill themselves: import every module of a package but its machinery.

Strategies and stopping rules register on import (``@register``), so a package's
``__init__`` imports each of its modules once, and a new one is picked up by being there.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Collection, Iterable


def import_modules(package: str, path: Iterable[str], skip: Collection[str]) -> None:
    """Import every module of ``package`` (its ``__path__``) whose name is not in ``skip``."""
    for module in pkgutil.iter_modules(path):
        if module.name not in skip:
            importlib.import_module(f"{package}.{module.name}")
