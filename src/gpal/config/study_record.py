"""What study a results folder holds, so that no run overwrites another study's results.

A run records its study in ``<results_dir>/study.json`` when it starts: the settings that
decide what each trace holds (the ``trial`` block, noise model, budgets, stopping rule,
each strategy's own fit) and the trials it plans. Before any job, a run whose settings
differ from the folder's record, or that plans fewer trials than the record (its
database and figures would be rebuilt without the others), is refused in one line that
names the difference and the way out: a results folder of its own. A run that adds
trials to the same settings extends the study. A folder without a record is taken unless
it holds traces the run does not plan (another study, recorded by nobody).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from gpal.files import atomic_path
from gpal.gp.schedule import DEFAULT_MODE

RECORD = "study.json"


def trial_settings(config: Mapping[str, Any]) -> dict[str, Any]:
    """The config's settings that decide what a trace holds (not which trials run), the
    trial's fit mode resolved to the default where the config names none (the same
    traces, so the same study)."""
    stopping = config.get("stopping", {})
    fit = {"mode": DEFAULT_MODE, **config["trial"].get("fit", {})}
    return {
        "trial": {**config["trial"], "fit": fit},
        "noise_model": config.get("noise_model"),
        "surface_budgets": config.get("surface_budgets", {}),
        "stopping": {"stop": stopping.get("stop"), "rules": stopping.get("rules", {})},
        "strategy_fit": {
            name: entry["fit"] for name, entry in config["strategies"].items() if "fit" in entry
        },
    }


def study_record(config: Mapping[str, Any], trials: Iterable[str]) -> dict[str, Any]:
    """The record of a run: its trial settings and its trials (paths in the folder)."""
    return {"settings": trial_settings(config), "trials": sorted(set(trials))}


def _flat(settings: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested settings as dotted keys: {"trial.fit.mode": "fast", ...} (an empty block
    has none, so a setting absent on one side reads as None there)."""
    out: dict[str, Any] = {}
    for key, value in settings.items():
        if isinstance(value, Mapping):
            out |= _flat(value, f"{prefix}{key}.")
        else:
            out[f"{prefix}{key}"] = value
    return out


def read_record(folder: Path) -> dict[str, Any] | None:
    """The folder's record, None if it has none; a file that is not one is refused."""
    path = folder / RECORD
    if not path.exists():
        return None
    try:
        record = json.loads(path.read_text())
        if not isinstance(record["settings"], dict) or not isinstance(record["trials"], list):
            raise TypeError
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ValueError(
            f"{path} is not a study record ({type(err).__name__}): remove it (the next run "
            "records its own study there)"
        ) from None
    return record


def _way_out(remove: str, what: str) -> str:
    """The two ways out of a refused run: a results folder of its own, or removing
    ``remove`` to let it replace ``what``."""
    return (
        "give this config its own results_dir (or --config results_dir=results/NAME), or "
        f"remove {remove} to let it replace {what}"
    )


def _unrecorded_problem(folder: Path, record: Mapping[str, Any]) -> str | None:
    """Why a run with ``record`` must not write into ``folder``, which has no record: it
    holds traces this run does not plan, of a study nobody recorded (its database and
    figures would be rebuilt without them). None if every trace there is planned."""
    traces = folder / "traces"
    held = {p.relative_to(traces).as_posix() for p in traces.glob("**/*.parquet")}
    unplanned = sorted(held - set(record["trials"]))
    if not unplanned:
        return None
    return (
        f"{folder}/ holds {len(held)} traces and no study record ({RECORD}); this config "
        f"does not plan {len(unplanned)} of them (e.g. {unplanned[0]}), which its database "
        f"and figures would lose: {_way_out(str(traces), 'them')}"
    )


def folder_problem(folder: Path, record: Mapping[str, Any]) -> str | None:
    """Why a run with ``record`` must not write into ``folder`` (None: it may)."""
    held = read_record(folder)
    if held is None:
        return _unrecorded_problem(folder, record)
    dropped = set(held["trials"]) - set(record["trials"])
    # a run that plans fewer trials also needs the traces gone (_unrecorded_problem)
    remove = f"{folder / RECORD} and {folder / 'traces'}" if dropped else f"{folder / RECORD}"
    way_out = _way_out(remove, "that study")
    theirs, ours = _flat(held["settings"]), _flat(record["settings"])
    keys = sorted(theirs.keys() | ours.keys())
    changed = [key for key in keys if theirs.get(key) != ours.get(key)]
    if changed:
        key = changed[0]
        more = f" and {len(changed) - 1} more" if len(changed) > 1 else ""
        return (
            f"{folder}/ holds another study's results ({key} is {theirs.get(key)!r} there, "
            f"{ours.get(key)!r} here{more}): {way_out}"
        )
    if dropped:
        return (
            f"{folder}/ holds a study of {len(held['trials'])} trials and this config plans "
            f"{len(held['trials']) - len(dropped)} of them (its database and figures would "
            f"lose the other {len(dropped)}, e.g. {sorted(dropped)[0]}): {way_out}"
        )
    return None


def write_record(folder: Path, record: Mapping[str, Any]) -> None:
    """Record the run's study in its folder (atomically: a killed run leaves the old one)."""
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_path(folder / RECORD) as tmp:
        tmp.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
