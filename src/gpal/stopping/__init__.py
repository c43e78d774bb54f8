"""Stopping rules, registered by name (like the strategies).

Built-in rules are the modules of this package; each uses ``@register_rule``. A rule
reads only the truth-free columns of a trace (:class:`TruthFreeTrace`) and is
configured by the ``stopping.rules`` section of the config.
"""

from __future__ import annotations

from gpal.discovery import import_modules
from gpal.stopping.base import (
    RULES,
    RuleInfo,
    SignalMissingError,
    StoppingError,
    StoppingRule,
    TruthColumnError,
    TruthFreeTrace,
    first_stop,
    held,
    make_rule,
    register_rule,
    rule_info,
)
from gpal.traces.schema import OTHER_COLUMNS, SIGNAL_COLUMNS, TRUTH_COLUMNS

#: Modules that are not rules: the rule machinery, and the evaluation of every rule on a
#: run with its report and figures.
_INFRASTRUCTURE = {"base", "evaluation", "figures", "report"}


import_modules(__name__, __path__, skip=_INFRASTRUCTURE)  # each registers itself

__all__ = [
    "OTHER_COLUMNS",
    "RULES",
    "SIGNAL_COLUMNS",
    "TRUTH_COLUMNS",
    "RuleInfo",
    "SignalMissingError",
    "StoppingError",
    "StoppingRule",
    "TruthColumnError",
    "TruthFreeTrace",
    "first_stop",
    "held",
    "make_rule",
    "register_rule",
    "rule_info",
]
