"""Trace and surface files: one Parquet file per trial of the trace schema
(:mod:`gpal.traces.schema`), with provenance metadata, written atomically, and read back
validated against the schema of its version.

Files are written to a temporary name in the destination folder and renamed, so a killed
run never leaves a partial trace.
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
from gpal.data.grid import Grid
from gpal.data.surfaces import Surface
from gpal.files import atomic_path
from gpal.traces.schema import TRACE_SCHEMA, TRACE_SCHEMA_VERSION, added_after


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
    timing: Mapping[str, float] | None = None,
) -> None:
    """Write one trial's trace with its configuration (and final map) as metadata, and
    ``timing``: the CPU and wall seconds of its trial loop (a measurement, not a result:
    kept out of the trace's columns so that traces compare bit for bit)."""
    meta: dict[str, object] = {
        "gpal.trial_config": dict(config),
        "gpal.trace_schema_version": TRACE_SCHEMA_VERSION,
    }
    if final_posterior is not None:
        meta["gpal.final_posterior"] = dict(final_posterior)
    if timing is not None:
        meta["gpal.timing"] = dict(timing)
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
