"""``--plugin FILE``: strategy modules imported before the parser is built."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from gpal.cli.common import fail


def load_plugins(argv: Sequence[str]) -> None:
    """Import every ``--plugin FILE`` (a strategy module using ``@register``) before the
    parser is built, so the plugin's strategy is among the allowed ``--strategy`` values."""
    from gpal.strategies import StrategyError, load_plugin

    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--plugin", action="append", default=[])
    known, _ = pre.parse_known_args(argv)
    for path in known.plugin:
        try:
            load_plugin(path)
        except StrategyError as err:
            fail(str(err))
