"""The trace contract: one Parquet file per trial, its schema, metadata and atomic write.

The schema is defined once here (pyarrow). Files are written to a temporary name in
the destination folder and renamed, so a killed run never leaves a partial trace.
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from gpal import __version__
from gpal.files import atomic_path
from gpal.grid import Grid
from gpal.surfaces import Surface

KEY_COLUMNS = ("surface", "strategy", "horizon", "seed")
#: Columns that measure time, not results; excluded when traces are compared.
TIMING_COLUMNS = ("fit_seconds", "step_seconds")
#: Version of the trace layout, in every trace's metadata (``gpal.trace_schema_version``).
#: Changes are additive (new nullable columns, :data:`ADDED_IN_VERSION`), so readers accept
#: every older version and read the columns it lacks as null; traces written before the
#: key existed are version 0.
TRACE_SCHEMA_VERSION = 2
#: The columns each schema version added: version 2 the truth-free stopping signals and
#: the reason the trial ended.
ADDED_IN_VERSION: dict[int, tuple[str, ...]] = {
    2: ("mean_change", "hp_change", "nlpd_ahead", "stop_reason"),
}

TRACE_SCHEMA = pa.schema(
    [
        pa.field("surface", pa.string(), nullable=False),
        pa.field("strategy", pa.string(), nullable=False),
        pa.field("horizon", pa.string(), nullable=False),
        pa.field("seed", pa.int64(), nullable=False),
        pa.field("step", pa.int32(), nullable=False),
        pa.field("phase", pa.string(), nullable=False),
        pa.field("cell", pa.int32(), nullable=False),
        pa.field("x1", pa.float64(), nullable=False),
        pa.field("x2", pa.float64(), nullable=False),
        pa.field("y_obs", pa.float64(), nullable=False),
        pa.field("y_true", pa.float64(), nullable=False),
        pa.field("distance", pa.float64(), nullable=False),
        pa.field("distance_cum", pa.float64(), nullable=False),
        pa.field("distance_3d_cum", pa.float64()),
        pa.field("rmse_true", pa.float64()),
        pa.field("rmse_obs", pa.float64()),
        pa.field("rmse_local", pa.float64()),
        pa.field("rmse_unvisited", pa.float64()),
        pa.field("var_mean", pa.float64()),
        pa.field("var_max", pa.float64()),
        pa.field("var_mean_local", pa.float64()),
        pa.field("var_max_local", pa.float64()),
        pa.field("loo_rmse", pa.float64()),
        pa.field("mean_change", pa.float64()),
        pa.field("hp_change", pa.float64()),
        pa.field("nlpd_ahead", pa.float64()),
        pa.field("constant", pa.float64()),
        pa.field("noise", pa.float64()),
        pa.field("outputscale", pa.float64()),
        pa.field("lengthscale1", pa.float64()),
        pa.field("lengthscale2", pa.float64()),
        pa.field("nll", pa.float64()),
        pa.field("jitter", pa.float64()),
        pa.field("refit", pa.bool_()),
        pa.field("pred_argmin_cell", pa.int32()),
        pa.field("pred_argmin_x1", pa.float64()),
        pa.field("pred_argmin_x2", pa.float64()),
        pa.field("fit_seconds", pa.float64()),
        pa.field("stop_reason", pa.string()),
        pa.field("step_seconds", pa.float64(), nullable=False),
    ]
)

#: What each trace column holds, in schema order (results/README.md lists them, from
#: :func:`trace_column_lines`). Model columns are null until the first model (at the
#: n0-th sample).
COLUMN_DOCS = {
    "surface": "the surface's catalog name",
    "strategy": "the exploration strategy's registry name",
    "horizon": "the strategy's horizon in cells, or global",
    "seed": "the trial's seed",
    "step": "0-based sample index; the row describes the state after this sample",
    "phase": "init (first n0 samples: random walk for GP strategies) or explore",
    "cell": "the grid cell sampled (gpal.grid.RAVEL_ORDER)",
    "x1": "the sampled cell's first coordinate (coordinate units, km)",
    "x2": "the sampled cell's second coordinate (coordinate units, km)",
    "y_obs": "the value observed there (the truth plus the surface's noise)",
    "y_true": "the noiseless truth there",
    "distance": "Euclidean step length from the previous sample (coordinate units, km)",
    "distance_cum": "the distance travelled so far (coordinate units, km)",
    "distance_3d_cum": "the same over the elevation (steps as hypot(step, rise); null on a "
    "surface without elevation)",
    "rmse_true": "RMSE of the posterior mean over all valid cells against the noiseless truth",
    "rmse_obs": "the same against the noisy field the rover observes",
    "rmse_local": "RMSE over the strategy's horizon square around the rover",
    "rmse_unvisited": "RMSE over cells not yet visited (the authors' definition, D3)",
    "var_mean": "mean posterior variance over the valid cells",
    "var_max": "largest posterior variance over the valid cells",
    "var_mean_local": "mean posterior variance over the horizon square around the rover",
    "var_max_local": "largest posterior variance over the horizon square around the rover",
    "loo_rmse": "leave-one-out RMSE of the GP on its training data (truth-free)",
    "mean_change": "RMS change of the posterior mean over the valid cells since the previous "
    "model (truth-free; null at the first model)",
    "hp_change": "at a refit: the largest relative change |new / old - 1| of the output scale, "
    "lengthscales and noise since the previous refit (truth-free; null at other rows)",
    "nlpd_ahead": "negative log predictive density of this row's observation under the model "
    "before it was added (one-step-ahead check, truth-free; null at the first model)",
    "constant": "the GP's constant mean",
    "noise": "the GP's observation-noise variance",
    "outputscale": "the kernel's output scale",
    "lengthscale1": "the kernel's lengthscale along x1",
    "lengthscale2": "the kernel's lengthscale along x2",
    "nll": "negative log marginal likelihood per sample at the fitted hyperparameters",
    "jitter": "diagonal jitter the Cholesky factor needed (0 if none)",
    "refit": "whether hyperparameters were (re)fitted at this step",
    "pred_argmin_cell": "cell of the posterior mean's minimum",
    "pred_argmin_x1": "that cell's first coordinate (coordinate units, km)",
    "pred_argmin_x2": "that cell's second coordinate (coordinate units, km)",
    "fit_seconds": "wall time of this step's model update (timing, not a result)",
    "stop_reason": "on the last row only, why the trial ended: budget, path_end (the "
    "strategy had no cell left), variance_stop, or rule:NAME (a stopping rule)",
    "step_seconds": "wall time of the whole step (timing, not a result)",
}


def trace_column_lines() -> list[str]:
    """One line per trace column, in schema order: its name, type, whether it may be null,
    and what it holds; results/README.md's ``trace-columns`` block is these lines."""
    return [
        f"`{field.name}` ({field.type}{', may be null' if field.nullable else ''}): "
        f"{COLUMN_DOCS[field.name]}"
        for field in TRACE_SCHEMA
    ]


class TraceError(ValueError):
    """A trace file is missing or does not match the schema; the message names the file."""


def library_versions() -> dict[str, str]:
    names = ("torch", "gpytorch", "numpy", "pandas", "pyarrow", "duckdb", "rasterio")
    versions: dict[str, str] = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "absent"
    return versions


def git_commit() -> str:
    """The commit of the checkout this package runs from, or 'unknown'."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        )
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance(extra: Mapping[str, object]) -> dict[bytes, bytes]:
    """Parquet key/value metadata: what produced the file, as JSON strings."""
    fields = {
        "gpal.version": __version__,
        "gpal.git_commit": git_commit(),
        "gpal.libraries": library_versions(),
        **extra,
    }
    return {
        k.encode(): json.dumps(v, sort_keys=True, default=str).encode() for k, v in fields.items()
    }


def to_table(trace: pd.DataFrame) -> pa.Table:
    """Cast a trace DataFrame to the one schema (missing optional columns become null)."""
    frame = trace.copy()
    for name in TRACE_SCHEMA.names:
        if name not in frame:
            frame[name] = None
    extra = [c for c in frame.columns if c not in TRACE_SCHEMA.names]
    if extra:
        raise TraceError(f"trace has columns outside the schema: {extra}; add them to TRACE_SCHEMA")
    return pa.Table.from_pandas(
        frame[TRACE_SCHEMA.names], schema=TRACE_SCHEMA, preserve_index=False
    )


def write_atomic(table: pa.Table, path: Path, meta: Mapping[str, object]) -> None:
    """Write ``table`` with provenance metadata to ``path`` atomically and durably.

    See :func:`gpal.files.atomic_path`: a unique temporary file, fsync, umask mode, rename.
    """
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **provenance(meta)})
    with atomic_path(Path(path)) as tmp:
        pq.write_table(table, tmp)


def write_trace(
    trace: pd.DataFrame,
    path: Path,
    config: Mapping[str, object],
    final_posterior: Mapping[str, list[float]] | None = None,
) -> None:
    """Write one trial's trace with its configuration (and final map) as metadata."""
    meta: dict[str, object] = {
        "gpal.trial_config": dict(config),
        "gpal.trace_schema_version": TRACE_SCHEMA_VERSION,
    }
    if final_posterior is not None:
        meta["gpal.final_posterior"] = dict(final_posterior)
    write_atomic(to_table(trace), path, meta)


def write_table(frame: pd.DataFrame, path: Path, config: Mapping[str, object]) -> None:
    """Write any result table (no fixed schema) with its trial configuration as metadata."""
    table = pa.Table.from_pandas(frame, preserve_index=False)
    write_atomic(table, path, {"gpal.trial_config": dict(config)})


def read_metadata(path: Path) -> dict[str, object]:
    raw = pq.read_schema(path).metadata or {}
    return {k.decode(): json.loads(v) for k, v in raw.items() if k.decode().startswith("gpal.")}


def schema_version(metadata: Mapping[bytes, bytes] | None) -> int:
    """The trace schema version a file's metadata declares (0 if it declares none)."""
    raw = (metadata or {}).get(b"gpal.trace_schema_version")
    try:
        return int(json.loads(raw)) if raw is not None else 0
    except (ValueError, TypeError):
        return -1  # not a version: validate_trace names it


def added_after(version: int) -> set[str]:
    """Columns a trace of schema ``version`` may lack: those later versions added."""
    return {name for v, names in ADDED_IN_VERSION.items() if v > version for name in names}


def validate_trace(path: Path) -> pa.Schema:
    """Raise :class:`TraceError` unless ``path`` exists and carries the trace schema of its
    version: every column of :data:`TRACE_SCHEMA` with its type, in order, except columns
    added after the file's version, which it may lack. Returns the file's schema."""
    path = Path(path)
    if not path.exists():
        raise TraceError(f"expected trace {path} is missing: rerun the trial (snakemake -j2)")
    try:
        schema = pq.read_schema(path)
    except (OSError, pa.ArrowInvalid) as err:
        raise TraceError(f"trace {path} is unreadable ({err}): delete it and rerun") from None
    version = schema_version(schema.metadata)
    if not 0 <= version <= TRACE_SCHEMA_VERSION:
        raise TraceError(
            f"trace {path} declares trace schema version {version}, but this gpal reads "
            f"versions 0 to {TRACE_SCHEMA_VERSION}: use the gpal that wrote it, or rerun the trial"
        )
    got = schema.remove_metadata()
    missing = sorted(set(TRACE_SCHEMA.names) - set(got.names) - added_after(version))
    wanted = pa.schema([f for f in TRACE_SCHEMA if f.name in set(got.names)])
    if missing or not got.equals(wanted):
        raise TraceError(
            f"trace {path} does not match the trace schema (missing {missing or 'none'}, "
            "or types differ): delete it and rerun the trial"
        )
    return schema


def read_table(path: Path) -> pa.Table:
    """A validated trace file as a table of the current schema: the columns its version
    predates are added as nulls, so every reader sees one layout."""
    validate_trace(path)
    table = pq.read_table(path)
    for index, field in enumerate(TRACE_SCHEMA):
        if field.name not in table.column_names:
            table = table.add_column(index, field, pa.nulls(table.num_rows, field.type))
    return table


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
    fitted = np.flatnonzero(table.column("rmse_true").is_valid().to_numpy(zero_copy_only=False))
    first = int(fitted[0]) if fitted.size else len(steps)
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
        if field.nullable and field.name not in MAY_BE_NULL:
            null = column.is_null().to_numpy(zero_copy_only=False)[first:]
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


def read_trace(path: Path) -> pd.DataFrame:
    """A trace file as a DataFrame of the current schema (see :func:`read_table`)."""
    return read_table(path).to_pandas()


SURFACE_SCHEMA = pa.schema(
    [
        pa.field("cell", pa.int32(), nullable=False),
        pa.field("i1", pa.int32(), nullable=False),
        pa.field("i2", pa.int32(), nullable=False),
        pa.field("x1", pa.float64(), nullable=False),
        pa.field("x2", pa.float64(), nullable=False),
        pa.field("truth", pa.float64()),
        pa.field("elevation", pa.float64()),
    ]
)


def write_surface(surface: Surface, path: Path) -> None:
    """One row per cell plus the grid description (spacing, units, origin) as metadata."""
    ij = surface.grid.ij_all
    frame = pd.DataFrame(
        {
            "cell": range(surface.size),
            "i1": ij[:, 0],
            "i2": ij[:, 1],
            "x1": surface.grid.coords[:, 0],
            "x2": surface.grid.coords[:, 1],
            "truth": surface.truth,
            "elevation": surface.elevation,
        }
    )
    table = pa.Table.from_pandas(frame, schema=SURFACE_SCHEMA, preserve_index=False)
    write_atomic(table, path, {"gpal.surface": surface.describe()})


def read_surface(path: Path) -> Surface:
    """Rebuild a :class:`Surface` from a gridded surface file."""
    path = Path(path)
    if not path.exists():
        raise TraceError(f"surface file {path} is missing: build it with `gpal grid-surface`")
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowInvalid) as err:
        raise TraceError(f"surface file {path} is unreadable ({err}): rebuild it") from None
    info = read_metadata(path).get("gpal.surface")
    if not isinstance(info, dict) or not table.schema.remove_metadata().equals(SURFACE_SCHEMA):
        raise TraceError(f"{path} is not a gpal surface file: rebuild it with `gpal grid-surface`")
    frame = table.to_pandas()
    grid = Grid(np.unique(frame["x1"].to_numpy()), np.unique(frame["x2"].to_numpy()))
    elevation = frame["elevation"].to_numpy(dtype=np.float64)
    known = {
        "name",
        "shape",
        "cells",
        "dx",
        "units",
        "origin",
        "ravel",
        "noise_model",
        "noise_variance",
    }
    return Surface(
        name=str(info["name"]),
        grid=grid,
        truth=frame["truth"].to_numpy(dtype=np.float64),
        noise_model=info["noise_model"],  # type: ignore[arg-type]
        noise_variance=float(info["noise_variance"]),  # type: ignore[arg-type]
        elevation=None if np.all(np.isnan(elevation)) else elevation,
        units=str(info["units"]),
        metadata={k: v for k, v in info.items() if k not in known},
    )
