"""Strategy plugins: a Python file outside gpal that registers strategies with ``@register``.

It is the one way to add a strategy without editing gpal: ``gpal trial --plugin FILE``
imports the file before the command line is parsed, and the workflow's rule file of the
strategy passes it (README "Adding a strategy").
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

from gpal.strategies.base import REGISTRY, StrategyError

#: The seconds a plugin strategy may take to choose one cell (``gpal trial
#: --step-seconds``, config ``plugin_step_seconds``; 0: no limit).
STEP_SECONDS = 60.0
#: The longest limit accepted: a day, far beyond any plugin's step and well inside what
#: the interval timer that enforces it can hold.
MAX_STEP_SECONDS = 86400.0

#: Plugin files imported so far (resolved path -> the strategies each registered), so
#: that naming a file twice in one process imports it once.
_LOADED: dict[Path, tuple[str, ...]] = {}
#: The file each plugin module was imported from, by module name.
_FILES: dict[str, Path] = {}


def check_step_seconds(seconds: float, name: str = "step_seconds") -> None:
    """Refuse a per-step limit outside [0, :data:`MAX_STEP_SECONDS`] or not a number, in
    one :class:`StrategyError` naming ``name`` (the flag or setting it came from): the
    timer would fail on NaN or a huge limit inside the plugin's step, and so blame the
    plugin, and would silently take a negative limit as none."""
    if not (math.isfinite(seconds) and 0 <= seconds <= MAX_STEP_SECONDS):
        raise StrategyError(
            f"{name} {seconds:g} is not a number of seconds in [0, {MAX_STEP_SECONDS:g}]: "
            f"give e.g. {STEP_SECONDS:g}, or 0 for no limit"
        )


def plugin_file(module: str) -> Path | None:
    """The plugin file module ``module`` (a class's ``__module__``) was imported from,
    None for a module that is not a plugin (gpal's own strategies)."""
    return _FILES.get(module)


def load_plugin(path: Path | str) -> tuple[str, ...]:
    """Import the strategy module at ``path``; return the names it registered.

    Every fault of the file (missing, not Python, a syntax error, an import that fails, a
    name registered twice, any other error on import) is a one-line
    :class:`StrategyError` naming the file and the fix."""
    path = Path(path)
    if not path.is_file():
        raise StrategyError(
            f"plugin file {path} does not exist: pass the path of a strategy module"
        )
    key = path.resolve()
    if key in _LOADED:
        return _LOADED[key]
    name = f"gpal_plugin_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise StrategyError(f"plugin file {path} is not a Python module: pass a .py file")
    module = importlib.util.module_from_spec(spec)
    before = set(REGISTRY)
    try:
        spec.loader.exec_module(module)
    except SyntaxError as err:
        raise StrategyError(
            f"plugin file {path} has a syntax error (line {err.lineno}: {err.msg}): fix it"
        ) from None
    except ImportError as err:
        missing = f"module {err.name!r}" if err.name else "a module"
        raise StrategyError(
            f"plugin file {path} imports {missing}, which cannot be imported "
            f"({str(err).splitlines()[0]}): install it or fix the import"
        ) from None
    except ValueError as err:  # a StrategyError, e.g. a name registered twice
        raise StrategyError(f"plugin file {path}: {str(err).splitlines()[0]}") from None
    except Exception as err:  # any other fault of the user's module, in one line
        reason = str(err).splitlines()[0] if str(err) else ""
        raise StrategyError(
            f"plugin file {path} fails on import ({type(err).__name__}: {reason}): fix it"
        ) from None
    _LOADED[key] = tuple(sorted(set(REGISTRY) - before))
    _FILES[name] = path
    return _LOADED[key]


def unload_plugin(path: Path | str) -> None:
    """Take back what :func:`load_plugin` registered from ``path`` (tests that load the
    workflow's plugin files, so that later ones see the registry as it was)."""
    key = Path(path).resolve()
    for name in _LOADED.pop(key, ()):
        REGISTRY.pop(name, None)
    for module, file in list(_FILES.items()):
        if Path(file).resolve() == key:
            del _FILES[module]
