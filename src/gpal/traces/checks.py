"""Check a trace file's content: finite numbers, no null model column once the first model
exists, and no finite nonsense; :func:`trace_problem` says in one line what is wrong."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from gpal.traces.schema import AUTHORS, NOT_COMPUTED_BY_AUTHORS, TRACE_SCHEMA
from gpal.traces.storage import TraceError, read_metadata, read_table

#: Model columns that may be null after the first model: no DEM on the flat benchmarks,
#: no unvisited cell left once every cell is visited, signals that compare with a
#: previous model or refit (none at the first), and the stop reason (last row only).
MAY_BE_NULL = frozenset(
    {"distance_3d_cum", "rmse_unvisited", "mean_change", "hp_change", "nlpd_ahead", "stop_reason"}
)

#: Columns that hold a distance, an error or a variance: a negative value is nonsense.
NON_NEGATIVE = (
    "distance", "distance_cum", "distance_3d_cum", "rmse_true", "rmse_obs", "rmse_local",
    "rmse_unvisited", "var_mean", "var_max", "var_mean_local", "var_max_local", "loo_rmse",
    "mean_change", "hp_change", "noise", "outputscale", "lengthscale1", "lengthscale2", "jitter",
)  # fmt: skip


def _nonsense(table: pa.Table, path: Path) -> list[str]:
    """Finite values no trial can produce: a negative distance, error or variance, a cell
    sampled twice, a cell outside the surface's grid (its size is in the metadata)."""
    steps = table.column("step").to_numpy()
    found = []
    for name in NON_NEGATIVE:
        values = table.column(name).to_numpy(zero_copy_only=False).astype(np.float64)
        hits = np.flatnonzero(np.nan_to_num(values, nan=0.0) < 0)
        if hits.size:
            found.append(
                f"column {name} has {hits.size} negative value(s), first at step "
                f"{steps[hits[0]]} (a distance, error or variance cannot be negative)"
            )
    cells = table.column("cell").to_numpy()
    seen: dict[int, int] = {}
    for step, cell in zip(steps, cells, strict=True):
        if int(cell) in seen:
            found.append(f"cell {cell} is sampled twice (steps {seen[int(cell)]} and {step})")
            break
        seen[int(cell)] = int(step)
    info = read_metadata(path).get("gpal.trial_config", {})
    size = info.get("surface_info", {}).get("cells") if isinstance(info, dict) else None
    if isinstance(size, int):
        argmin = table.column("pred_argmin_cell").to_numpy(zero_copy_only=False)
        for name, values in (("cell", cells), ("pred_argmin_cell", argmin)):
            values = np.asarray(values, dtype=np.float64)
            hits = np.flatnonzero((values < 0) | (values >= size))
            if hits.size:
                found.append(
                    f"column {name} holds cell {int(values[hits[0]])} at step "
                    f"{steps[hits[0]]}, outside the grid of {size} cells"
                )
    return found


def _may_be_null(path: Path) -> tuple[frozenset[str], bool]:
    """Columns that may be null after the first model, and whether rows without a model
    are allowed: an authors' trace (:mod:`gpal.reference`) leaves gpal's own signals null
    and has no model on its last sample (the scripts never fit one there)."""
    config = read_metadata(path).get("gpal.trial_config", {})
    if isinstance(config, dict) and config.get("implementation") == AUTHORS:
        return MAY_BE_NULL | set(NOT_COMPUTED_BY_AUTHORS), True
    return MAY_BE_NULL, False


def trace_problem(path: Path) -> str | None:
    """What is wrong with a trace file, in one line with the fix, or None if nothing is.

    Wrong: missing or unreadable, not the trace schema, no model fitted, a NaN or
    infinite number, a null model column once the first model exists, or finite
    nonsense (see :func:`_nonsense`). Nulls are
    expected before the first model (rows before n0 samples) and in :data:`MAY_BE_NULL`;
    NaN never is (the trace writer stores a missing float as null).
    """
    import pyarrow.compute as pc

    try:
        table = read_table(path)
    except TraceError as err:
        return str(err)
    steps = table.column("step").to_numpy()
    modelled = table.column("rmse_true").is_valid().to_numpy(zero_copy_only=False)
    fitted = np.flatnonzero(modelled)
    first = int(fitted[0]) if fitted.size else len(steps)
    may_be_null, unmodelled_rows = _may_be_null(Path(path))
    checked = modelled[first:] if unmodelled_rows else np.ones(len(steps) - first, dtype=bool)
    found: list[str] = []  # one phrase per bad column
    for field in TRACE_SCHEMA:
        column = table.column(field.name)
        if pa.types.is_floating(field.type):
            bad = pc.fill_null(pc.invert(pc.is_finite(column)), False)
            hits = np.flatnonzero(bad.to_numpy(zero_copy_only=False))
            if hits.size:
                found.append(
                    f"column {field.name} has {hits.size} NaN or infinite value(s), "
                    f"first at step {steps[hits[0]]}"
                )
                continue
        if field.nullable and field.name not in may_be_null:
            null = column.is_null().to_numpy(zero_copy_only=False)[first:] & checked
            if null.any():
                found.append(
                    f"column {field.name} is null after the first model "
                    f"(step {steps[first + int(np.argmax(null))]}; a NaN result?)"
                )
    found += _nonsense(table, Path(path))
    if not fitted.size:
        found.insert(0, "no model was fitted (rmse_true is null in every row)")
    if not found:
        return None
    more = f" (and {len(found) - 1} more column(s))" if len(found) > 1 else ""
    return f"trace {path}: {found[0]}{more}: delete it and rerun its trial (snakemake -j2)"
