"""Stop once every one of several rules has said stop (each at its own step, or earlier)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from gpal.stopping.base import (
    Builder,
    Settings,
    StoppingError,
    StoppingRule,
    TruthFreeTrace,
    register_rule,
)


@register_rule("all_of")
@dataclass(frozen=True)
class AllOf:
    """Stop at the first model by which every rule in ``rules`` has fired, each with its
    own parameters. The default pairs a content signal (the map stopped moving,
    ``mean_change``) with a coverage signal (no cell much in doubt, ``variance_ratio``):
    either alone can be fooled, by a flat region or by a field smoother than it looks."""

    rules: tuple[str, ...] = ("mean_change", "variance_ratio")
    members: tuple[StoppingRule, ...] = field(init=False, default=(), repr=False, compare=False)

    @classmethod
    def from_settings(
        cls, params: Mapping[str, object], settings: Settings, make: Builder
    ) -> AllOf:
        names = tuple(params.get("rules", cls.rules))  # type: ignore[call-overload]
        if len(names) < 2 or len(set(names)) != len(names) or "all_of" in names:
            raise StoppingError(
                f"stopping rule all_of: rules {list(names)} must name two or more "
                "different rules other than all_of"
            )
        rule = cls(rules=names)
        object.__setattr__(rule, "members", tuple(make(name, settings) for name in names))
        return rule

    @property
    def needs(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(name for m in self.members for name in m.needs))

    def stop_flags(self, trace: TruthFreeTrace) -> np.ndarray:
        fired = [np.maximum.accumulate(m.stop_flags(trace)) for m in self.members]
        return np.logical_and.reduce(fired) if fired else np.zeros(len(trace), dtype=bool)
