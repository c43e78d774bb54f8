"""What a stopping rule sees, what it must provide, and the registry of rules by name.

A stopping rule tells a rover when to stop sampling, from what it has measured and what
its model says, never from the truth: it receives a :class:`TruthFreeTrace`, which holds
only the :data:`~gpal.traces.schema.SIGNAL_COLUMNS` of a trace, and reading any other column raises
:class:`TruthColumnError`. It answers with one flag per row, "stop here", computed from
that row and the rows before it only (causal: a test checks every registered rule on
prefixes), so the same rule can end a running trial and be evaluated on stored traces.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np
import pandas as pd

from gpal.traces.schema import SIGNAL_COLUMNS, TRUTH_COLUMNS


class StoppingError(ValueError):
    """An unknown rule, a parameter it does not have, or a value it does not accept."""


class TruthColumnError(StoppingError):
    """A stopping rule asked for a column that uses the truth."""


class SignalMissingError(StoppingError):
    """A stopping rule asked for a signal the trace does not record (an older trace)."""


class TruthFreeTrace:
    """The rows of a trace (in step order) as float arrays of its truth-free columns.

    ``trace["loo_rmse"]`` is one value per row (NaN before the first model);
    asking for a truth column raises :class:`TruthColumnError`, for a signal the trace
    lacks :class:`SignalMissingError` (and :meth:`recorded` says whether a signal has any
    value). Nothing else of the trace is kept.
    """

    def __init__(self, columns: Mapping[str, Iterable[object]]) -> None:
        self._columns = {
            name: _floats(values) for name, values in columns.items() if name in SIGNAL_COLUMNS
        }
        lengths = {len(v) for v in self._columns.values()}
        if len(lengths) > 1:
            raise StoppingError(f"signal columns of different lengths {sorted(lengths)}")
        self._length = lengths.pop() if lengths else 0

    @classmethod
    def from_frame(cls, frame: pd.DataFrame) -> TruthFreeTrace:
        """The truth-free columns of a trace DataFrame (rows sorted by step)."""
        frame = frame.sort_values("step")
        return cls({name: frame[name] for name in SIGNAL_COLUMNS if name in frame.columns})

    @classmethod
    def from_rows(
        cls, rows: list[dict[str, object]], names: Iterable[str] = SIGNAL_COLUMNS
    ) -> TruthFreeTrace:
        """The truth-free columns ``names`` of trace rows as a running trial holds them."""
        return cls({name: [row.get(name) for row in rows] for name in names})

    def __len__(self) -> int:
        return self._length

    def __getitem__(self, name: str) -> np.ndarray:
        if name in TRUTH_COLUMNS:
            raise TruthColumnError(
                f"stopping rules may not read {name!r}: it uses the truth; read only "
                f"{', '.join(SIGNAL_COLUMNS)}"
            )
        if name not in SIGNAL_COLUMNS:
            raise StoppingError(f"{name!r} is not a signal column: use one of {SIGNAL_COLUMNS}")
        values = self._columns.get(name)
        if values is None:
            raise SignalMissingError(
                f"the trace does not record {name!r} (written before trace schema version 2?)"
            )
        return values

    def recorded(self, name: str) -> bool:
        """Whether the trace holds ``name`` with at least one value (a trace of an older
        schema version read from the database holds the column, but only nulls)."""
        values = self._columns.get(name)
        return values is not None and bool(np.isfinite(values).any())

    def head(self, rows: int) -> TruthFreeTrace:
        """The first ``rows`` rows: what the rover knew after them."""
        return TruthFreeTrace({name: values[:rows] for name, values in self._columns.items()})


def _floats(values: Iterable[object]) -> np.ndarray:
    """Numbers (booleans as 0/1) as float64, a missing value (None, NA) as NaN."""
    series = values if isinstance(values, pd.Series) else pd.Series(list(values), dtype=object)
    return pd.to_numeric(series, errors="raise").astype(np.float64).to_numpy()


def held(condition: np.ndarray, window: int) -> np.ndarray:
    """True at row i when ``condition`` holds at rows i - window + 1 .. i (all of them)."""
    ok = np.asarray(condition, dtype=bool)
    rows = np.arange(ok.size)
    last_miss = np.maximum.accumulate(np.where(ok, -1, rows)) if ok.size else rows
    return rows - last_miss >= window  # rows - last_miss: the run of Trues ending at each row


def first_stop(flags: np.ndarray) -> int | None:
    """The first row whose flag says stop, or None if the rule never stops."""
    hits = np.flatnonzero(flags)
    return int(hits[0]) if hits.size else None


class StoppingRule(Protocol):
    """The contract every stopping rule meets.

    ``needs`` names the signal columns it reads (the evaluation skips a rule whose
    signals a trace does not record); ``stop_flags`` returns one bool per row of the
    trace, True where the rule would stop, using rows up to that one only.
    """

    name: ClassVar[str]
    needs: tuple[str, ...]

    def stop_flags(self, trace: TruthFreeTrace) -> np.ndarray: ...


Settings = Mapping[str, Mapping[str, object]]  # rule name -> its parameters
Builder = Callable[[str, Settings], StoppingRule]


@dataclass(frozen=True)
class RuleInfo:
    """A registered rule: its class (a dataclass of its parameters) and its description."""

    name: str
    factory: type
    doc: str

    @property
    def parameters(self) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(self.factory) if f.init)

    @property
    def parameter_schemas(self) -> dict[str, dict[str, object]]:
        """The JSON schema of each parameter's value, from the type of its default: a
        float a positive number and an int a positive integer (what :func:`positive`
        checks in every rule), a tuple of names a list of other rules
        (``#/$defs/rule_list`` of the config schema)."""
        schemas: dict[str, dict[str, object]] = {}
        for f in dataclasses.fields(self.factory):
            if not f.init:
                continue
            if isinstance(f.default, bool) or not isinstance(f.default, float | int | tuple):
                raise TypeError(f"stopping rule {self.name}: parameter {f.name} has no schema")
            if isinstance(f.default, tuple):
                schemas[f.name] = {"$ref": "#/$defs/rule_list"}
            elif isinstance(f.default, float):
                schemas[f.name] = {
                    "type": "number", "exclusiveMinimum": 0, "x-fix": "use a positive number"
                }  # fmt: skip
            else:
                schemas[f.name] = {
                    "type": "integer", "minimum": 1, "x-fix": "use a positive integer"
                }  # fmt: skip
        return schemas


RULES: dict[str, RuleInfo] = {}


def register_rule(name: str) -> Callable[[type], type]:
    """Class decorator: add a stopping rule (a dataclass) under ``name``."""

    def decorate(cls: type) -> type:
        if name in RULES:
            raise StoppingError(f"stopping rule {name!r} is registered twice; pick another name")
        cls.name = name
        RULES[name] = RuleInfo(name, cls, cls.__doc__ or "")
        return cls

    return decorate


def rule_info(name: str) -> RuleInfo:
    if name not in RULES:
        raise StoppingError(
            f"unknown stopping rule {name!r}: use one of {', '.join(sorted(RULES))}"
        )
    return RULES[name]


def make_rule(
    name: str, settings: Settings | None = None, members: Builder | None = None
) -> StoppingRule:
    """The rule ``name`` with its parameters from ``settings[name]`` (defaults for the
    rest); a rule made of other rules takes theirs from ``settings`` too, built by
    ``members`` (default: this function; an evaluation passes one that caches)."""
    settings = settings or {}
    info = rule_info(name)
    params = dict(settings.get(name, {}))
    unknown = sorted(set(params) - set(info.parameters))
    if unknown:
        raise StoppingError(
            f"stopping rule {name} has no parameter {', '.join(map(repr, unknown))}: "
            f"its parameters are {', '.join(info.parameters)}"
        )
    build = getattr(info.factory, "from_settings", None)
    if build is not None:
        return build(params, settings, members or make_rule)
    return info.factory(**params)


def positive(rule: str, name: str, value: object, integer: bool = False) -> None:
    """Refuse a parameter that is not a positive number (a positive integer)."""
    kind = "integer" if integer else "number"
    ok = isinstance(value, int) if integer else isinstance(value, int | float)
    if isinstance(value, bool) or not ok or not value > 0:  # type: ignore[operator]
        raise StoppingError(f"stopping rule {rule}: {name} = {value!r} must be a positive {kind}")
