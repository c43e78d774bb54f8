"""``--plugin FILE``: strategy modules imported before the parser is built."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from gpal.cli.common import fail


def load_plugins(argv: Sequence[str]) -> None:
    """Import every ``--plugin FILE`` (a strategy module using ``@register``) before the
    parser is built, so the plugin's strategy is among the allowed ``--strategy`` values."""
    import importlib.util

    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--plugin", action="append", default=[])
    known, _ = pre.parse_known_args(argv)
    for path in map(Path, known.plugin):
        if not path.is_file():
            fail(f"plugin file {path} does not exist: pass the path of a strategy module")
        spec = importlib.util.spec_from_file_location(f"gpal_plugin_{path.stem}", path)
        if spec is None or spec.loader is None:
            fail(f"plugin file {path} is not a Python module: pass a .py file")
        module = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(module)
        except SyntaxError as err:
            fail(f"plugin file {path} has a syntax error (line {err.lineno}: {err.msg}): fix it")
        except ImportError as err:
            missing = f"module {err.name!r}" if err.name else "a module"
            fail(
                f"plugin file {path} imports {missing}, which cannot be imported "
                f"({str(err).splitlines()[0]}): install it or fix the import"
            )
        except ValueError as err:  # a StrategyError, e.g. a name registered twice
            fail(f"plugin file {path}: {str(err).splitlines()[0]}")
        except Exception as err:  # any other fault of the user's module, in one line
            reason = str(err).splitlines()[0] if str(err) else ""
            fail(f"plugin file {path} fails on import ({type(err).__name__}: {reason}): fix it")
