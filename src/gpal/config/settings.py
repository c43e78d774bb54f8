"""The configuration schema shipped with gpal, and the checks every trial setting passes.

The workflow config (``workflow/config.yaml`` and overrides) and ``gpal trial
--settings-json`` are validated against the same schema, ``config.schema.yaml`` in this
package, so a setting the pipeline refuses is refused by the command line too. JSON
Schema and ``json.loads`` both let NaN and Infinity through, so every number is also
checked to be finite. A failure is one line naming the key and the fix.
"""

from __future__ import annotations

import copy
import math
import numbers
from collections.abc import Iterable, Mapping
from functools import cache
from pathlib import Path

import jsonschema
import yaml

from gpal.figures.formats import FIGURE_FORMATS
from gpal.gp.schedule import MODES, PRECISIONS
from gpal.yaml_files import read_yaml

CONFIG_SCHEMA_FILE = Path(__file__).with_name("config.schema.yaml")


class SettingsError(ValueError):
    """A setting the schema forbids; the message names the key and the fix."""


@cache
def _parsed_schema() -> dict:
    """The schema file, parsed once per process (a trial validates its settings more than
    once)."""
    return read_yaml(CONFIG_SCHEMA_FILE)


def config_schema(surface_names: Iterable[str] = ()) -> dict:
    """The config schema, with the allowed surface names (from the surface catalog), fit
    modes and precisions (:data:`gpal.gp.schedule.MODES`, ``PRECISIONS``) and figure formats
    (:data:`gpal.figures.formats.FIGURE_FORMATS`): a fresh copy, which the caller may
    change."""
    schema = copy.deepcopy(_parsed_schema())
    _add_stopping_rules(schema)
    schema["$defs"]["fit"]["properties"]["mode"]["enum"] = list(MODES)
    schema["$defs"]["fit"]["properties"]["precision"]["enum"] = list(PRECISIONS)
    figures = schema["properties"]["figures"]["properties"]
    figures["format"]["enum"] = list(FIGURE_FORMATS)
    names = sorted(surface_names)
    if names:
        schema["$defs"]["surface"]["enum"] = names
    return schema


def _add_stopping_rules(schema: dict) -> None:
    """Fill the stopping part of ``schema`` from the registered rules
    (:data:`gpal.stopping.RULES`): the names ``stopping.stop`` allows, each rule's
    parameters in ``stopping.rules`` (:attr:`~gpal.stopping.base.RuleInfo.parameter_schemas`)
    and, as lists of values, in ``stopping.evaluation.candidates``, and the rules a
    combined rule may be made of."""
    from gpal.stopping import RULES

    def rule_object(properties: dict) -> dict:
        return {"type": "object", "additionalProperties": False, "properties": properties}

    params = {name: info.parameter_schemas for name, info in RULES.items()}
    defs = schema["$defs"]
    defs["stopping_rules"]["properties"] = {name: rule_object(p) for name, p in params.items()}
    defs["rule_list"]["items"] = {
        "enum": [name for name, info in RULES.items() if "rules" not in info.parameters]
    }
    stopping = schema["properties"]["stopping"]["properties"]
    stopping["stop"]["enum"] = [None, *RULES]
    stopping["evaluation"]["properties"]["candidates"]["properties"] = {
        name: rule_object(
            {key: {"type": "array", "minItems": 1, "items": value} for key, value in p.items()}
        )
        for name, p in params.items()
    }


def config_error(message: object) -> SystemExit:
    """The exception the workflow raises for a config it cannot run: ``config: MESSAGE``,
    the message's first line only. Snakemake prints a SystemExit's text as it is (no
    traceback), releases its lock and exits with status 1."""
    lines = str(message).splitlines()
    return SystemExit(f"config: {lines[0] if lines else 'invalid'}")


class _UniqueKeyLoader(yaml.SafeLoader):
    """A YAML loader that refuses a mapping with the same key twice (PyYAML keeps the
    last one silently, so a strategy or ``surfaces:`` written twice would vanish)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set[object] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise SettingsError(
                    f"line {key_node.start_mark.line + 1}: key {key!r} appears twice in one "
                    "mapping (YAML keeps only the last): keep one"
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def config_file_problem(path: Path) -> str | None:
    """``FILE line N: ...`` for a config file that is not valid YAML (where the parser
    stopped, and why) or repeats a key in one mapping, else None (a file that cannot be
    read is left to Snakemake's own message, which names it)."""
    try:
        yaml.load(Path(path).read_text(), Loader=_UniqueKeyLoader)
    except SettingsError as err:
        return f"{path} {err}"
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        why = ": ".join(filter(None, (err.context, err.problem)))
        return f"{path}{where}: not valid YAML ({why}): fix the syntax there"
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None
    return None


#: The types a value nested in Snakemake's ``--config`` should have had, when it arrives
#: as text (Snakemake passes nested values on as strings).
TEXT_FROM_CONFIG = ("integer", "number", "boolean")


def error_line(error: jsonschema.ValidationError, prefix: str = "config") -> str:
    """One line naming the offending key (or value) and the fix, for a jsonschema error."""
    where = ".".join(str(part) for part in error.absolute_path)
    if error.validator == "additionalProperties" and error.validator_value is False:
        allowed = sorted(error.schema.get("properties", {}))
        unknown = ", ".join(repr(key) for key in sorted(set(error.instance) - set(allowed)))
        under = f"under {where}" if where else "at the top level"
        return f"{prefix}: unknown key {unknown} {under}: allowed are {', '.join(allowed)}"
    wanted = error.validator_value if error.validator == "type" else None
    types = set(wanted) if isinstance(wanted, list) else {wanted}
    if isinstance(error.instance, str) and "number" in types and _exponent(error.instance):
        return (
            f"{prefix}: {where}: {error.instance!r} is text, not a number: YAML reads an "
            f"exponent without a decimal point as text, write {_decimal(error.instance)}"
        )
    if prefix == "config" and isinstance(error.instance, str) and wanted in TEXT_FROM_CONFIG:
        return (
            f"{prefix}: {where}: {error.instance!r} is text, not {wanted}: values nested in "
            "--config (e.g. trial={n0: 12}) arrive as text; set them in a YAML file "
            "and pass it with --configfile"
        )
    message = " ".join(error.message.split())
    fix = error.schema.get("x-fix") if isinstance(error.schema, Mapping) else None
    if fix:  # the schema's own advice for this value (keyword x-fix, ignored by validation)
        return f"{prefix}: {where or 'top level'}: {message}: {fix}"
    schema = f"gpal/config/{CONFIG_SCHEMA_FILE.name}"
    return f"{prefix}: {where or 'top level'}: {message}: fix it (see {schema})"


def _exponent(text: str) -> bool:
    """Whether ``text`` is a number in exponent notation that YAML 1.1 (PyYAML) reads as a
    string because its mantissa has no decimal point, e.g. '1e-9'."""
    mantissa, e, _ = text.strip().lower().partition("e")
    return bool(e) and "." not in mantissa and _is_float(text)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _decimal(text: str) -> str:
    """'1e-9' as YAML reads it as a number: '1.0e-9'."""
    mantissa, _, exponent = text.strip().lower().partition("e")
    return f"{mantissa}.0e{exponent}"


def non_finite(value: object, where: str = "") -> str | None:
    """The dotted path of the first NaN or infinite number in ``value``, else None."""
    if isinstance(value, float) and not math.isfinite(value):
        return where or "top level"
    if isinstance(value, Mapping):
        items: Iterable[tuple[object, object]] = value.items()
    elif isinstance(value, list | tuple):
        items = enumerate(value)
    else:
        return None
    for key, item in items:
        found = non_finite(item, f"{where}.{key}" if where else str(key))
        if found:
            return found
    return None


def _is_integer(checker: object, instance: object) -> bool:
    """An integer as Python means it (``numbers.Integral``, NumPy's too), never a bool or
    a float: JSON Schema would count 10.0 as the integer 10, which a sample count, a seed
    or an iteration count cannot be in Python (``range(10.0)`` fails)."""
    return isinstance(instance, numbers.Integral) and not isinstance(instance, bool)


#: JSON Schema 2020-12 with :func:`_is_integer` for the type ``integer``.
VALIDATOR = jsonschema.validators.extend(
    jsonschema.Draft202012Validator,
    type_checker=jsonschema.Draft202012Validator.TYPE_CHECKER.redefine("integer", _is_integer),
)


def check(instance: object, schema: Mapping, prefix: str = "config") -> None:
    """Raise :class:`SettingsError` (one line) unless ``instance`` is finite and valid.

    An unknown key is reported before what it causes (e.g. 'seedz' makes 'seeds' missing).
    """
    where = non_finite(instance)
    if where:
        raise SettingsError(f"{prefix}: {where} is not a finite number: give a finite value")
    errors = sorted(
        VALIDATOR(schema).iter_errors(instance),
        key=lambda e: (e.validator != "additionalProperties", list(map(str, e.path))),
    )
    if errors:
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise SettingsError(error_line(errors[0], prefix) + more)


def settings_json_schema() -> dict:
    """The schema of one trial's settings (``gpal trial --settings-json``): any subset of
    the config's ``trial`` section, the one trial's ``budget_samples`` (the workflow sets
    it from ``surface_budgets``), and the stopping rule ``stop`` with the rules'
    parameters ``stopping`` (the config's ``stopping.stop`` and ``stopping.rules``)."""
    schema = config_schema()
    stopping = schema["properties"]["stopping"]["properties"]
    properties = {
        **schema["properties"]["trial"]["properties"],
        "budget_samples": {"$ref": "#/$defs/budget_samples"},
        "stop": stopping["stop"],
        "stopping": stopping["rules"],
    }
    return {
        "type": "object",
        "additionalProperties": False,
        "properties": properties,
        "$defs": schema["$defs"],
    }


def check_trial_settings(settings: Mapping[str, object], prefix: str = "--settings-json") -> None:
    """A trial's settings against :func:`settings_json_schema`."""
    check(settings, settings_json_schema(), prefix)


def sample_budget(budget_fraction: float, budget_samples: int | None, cells: int) -> int:
    """A trial's budget n_max: ``budget_samples`` if set, else ceil(budget_fraction x cells)
    (docs/algorithm.md "One trial"), the same for every strategy."""
    if budget_samples is not None:
        return int(budget_samples)
    # round first: 0.07 * 100 is 7.000000000000001 in floating point and would give 8
    return math.ceil(round(budget_fraction * cells, 9))


def walk_problem(n0: int, budget: int) -> str | None:
    """Why a science-driven trial cannot run its initial walk of ``n0`` samples within
    ``budget`` (None: it can). A walk as long as the budget leaves the strategy no
    decision, so the trial would measure the walk alone."""
    if n0 >= budget:
        return f"n0 = {n0} is not below the budget of {budget} samples"
    return None


def check_stopping_section(section: object, prefix: str = "--settings-json") -> None:
    """The config's ``stopping`` section (stop, rules, evaluation) against its schema."""
    schema = config_schema()
    check(section, {**schema["properties"]["stopping"], "$defs": schema["$defs"]}, prefix)
