"""Build ``results/gpal.duckdb`` from the declared trace and surface files.

Tables: ``surfaces`` (facts per surface), ``surface_cells`` (every cell's truth and
elevation), ``trials`` (one row per trial with its configuration), ``metrics`` (one
row per trial, :func:`gpal.metrics.trial_metrics`), ``final_predictions`` (the last
model's mean and variance per cell), ``summary`` (``sql/summary.sql``) and
``compat_metrics`` (what the authors' scripts measured, ``sql/compat.sql``), the view
``followup_metrics`` (the follow-up study's per-trial metrics, ``sql/followup.sql``);
``traces``
(every trace row, copied from the trace files) and a ``trace_files`` view that reads the
trace files themselves, by absolute path.

The file is self-contained: every table, ``traces`` included, is stored in it, so it
opens from any directory and can be copied or shared as one file; the Parquet traces
stay the source of truth (the database is rebuilt from them) and ``trace_files`` reads
them where they lie. It is written in DuckDB's storage format v1.0.0
(:data:`STORAGE_VERSION`), which every DuckDB from 1.0.0 on reads, not only the one that
wrote it. The ``horizon`` column of every table is of the ENUM type ``horizon_enum``,
whose values are in numeric order with ``global`` last (1, 2, 5, 10, global), so any
``ORDER BY horizon`` sorts horizons as numbers, not as text.

The database is built in a temporary file, checkpointed, reopened and checked, and only
then renamed, so a failed build (a full disk included) leaves the previous database as it
was.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from importlib import resources
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pyarrow as pa

from gpal.files import atomic_path, commit, temporary_name, write_error, write_text
from gpal.metrics import MIN_SETTLED, SurfaceFacts, metrics_table, trial_metrics
from gpal.pages import markdown_table
from gpal.settings import sample_budget
from gpal.storage import (
    KEY_COLUMNS,
    TRACE_SCHEMA,
    TraceError,
    read_metadata,
    read_surface,
    read_trace,
)
from gpal.surfaces import Surface

#: DuckDB storage format the database is written in: readable by DuckDB 1.0.0 and later.
STORAGE_VERSION = "v1.0.0"
#: The ENUM type of every ``horizon`` column (values in :func:`horizon_order`).
HORIZON_TYPE = "horizon_enum"


def horizon_key(horizon: str) -> tuple[int, int]:
    """Sort key of a horizon: whole cells in numeric order, then ``global``."""
    return (1, 0) if horizon == "global" else (0, int(horizon))


def horizon_order(horizons: Iterable[object]) -> list[str]:
    """The distinct horizons in numeric order, ``global`` last: 1, 2, 5, 10, global."""
    return sorted({str(h) for h in horizons}, key=horizon_key)


def sql(name: str) -> str:
    """The text of a packaged SQL file, e.g. ``sql("summary.sql")``."""
    return resources.files("gpal").joinpath("sql", name).read_text()


def surface_facts(surface: Surface) -> SurfaceFacts:
    argmin = surface.grid.coords[surface.argmin_cell]
    return SurfaceFacts(
        cells=int(np.isfinite(surface.truth).sum()),
        truth_min=float(np.nanmin(surface.truth)),
        truth_max=float(np.nanmax(surface.truth)),
        argmin_x1=float(argmin[0]),
        argmin_x2=float(argmin[1]),
        dx=float(surface.grid.dx),
    )


#: What each analytic formula's field is; a raster's field is named by its file.
FORMULA_FIELDS = {"parabola": "parabola f(x1, x2)", "townsend": "Townsend function f(x1, x2)"}


def field_description(surface: Surface) -> tuple[str, str]:
    """The mapped field's name and unit, for figure labels: e.g. ('LAMP on/off ratio',
    'dimensionless'). Analytic benchmarks are dimensionless; a raster is named after
    its file (the LAMP on/off ratio is a ratio of two count rates)."""
    formula = surface.metadata.get("formula")
    if isinstance(formula, str):
        return FORMULA_FIELDS.get(formula, formula), "dimensionless"
    source = surface.metadata.get("source", {})
    raster = str(source.get("lamp", "")) if isinstance(source, dict) else ""
    if "onoffratio" in raster.lower().replace("-", "").replace("_", ""):
        return "LAMP on/off ratio", "dimensionless"
    return (f"raster {raster}" if raster else "field"), "raster units"


def _surface_tables(paths: Sequence[Path]) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    facts_rows, cells, facts = [], [], {}
    for path in paths:
        surface = read_surface(path)
        fact = surface_facts(surface)
        facts[surface.name] = fact
        facts_rows.append(
            {
                "surface": surface.name,
                **fact.__dict__,
                "dx": surface.grid.dx,
                "n1": surface.grid.shape[0],
                "n2": surface.grid.shape[1],
                "units": surface.units,
                "field": field_description(surface)[0],
                "field_unit": field_description(surface)[1],
                "noise_model": surface.noise_model,
                "noise_variance": surface.noise_variance,
            }
        )
        cells.append(
            pd.DataFrame(
                {
                    "surface": surface.name,
                    "cell": np.arange(surface.size),
                    "x1": surface.grid.coords[:, 0],
                    "x2": surface.grid.coords[:, 1],
                    "truth": surface.truth,
                    "elevation": surface.elevation,
                }
            )
        )
    return pd.DataFrame(facts_rows), pd.concat(cells, ignore_index=True), facts


def _trial_row(path: Path, meta: dict) -> dict[str, object]:
    config = meta.get("gpal.trial_config", {})
    fit = config.get("fit", {})
    return {
        **{key: config.get(key) for key in KEY_COLUMNS},
        "fit_mode": fit.get("mode"),
        "fit_settings": str(fit),
        "base_seed": config.get("base_seed"),
        "n0": config.get("n0"),
        "budget_fraction": config.get("budget_fraction"),
        "variance_stop": config.get("variance_stop"),
        "stop_rule": config.get("stop"),
        "gpal_version": meta.get("gpal.version"),
        "git_commit": meta.get("gpal.git_commit"),
        "path": str(path),
    }


def _budget(meta: dict, facts: SurfaceFacts) -> int:
    """The trial's sample budget, from its recorded settings and its surface's cells."""
    config = meta.get("gpal.trial_config", {})
    return sample_budget(config.get("budget_fraction"), config.get("budget_samples"), facts.cells)


def _final_predictions(keys: dict[str, object], meta: dict) -> pd.DataFrame | None:
    final = meta.get("gpal.final_posterior")
    if not final:
        return None
    mean = np.asarray(final["mean"])
    return pd.DataFrame(
        {**keys, "cell": np.arange(mean.size), "mean": mean, "variance": final["variance"]}
    )


def trial_keys(path: Path, trace: pd.DataFrame) -> dict[str, object]:
    """The trial's keys (surface, strategy, horizon, seed), checked against its path.

    Every row must hold the same keys, and each ``key=value`` folder or file name in
    the path (the layout the pipeline writes) must agree with them, so a trace copied
    or renamed into another trial's place is refused rather than counted twice.
    """
    keys: dict[str, object] = {}
    for key in KEY_COLUMNS:
        values = trace[key].unique()
        if len(values) != 1:
            raise TraceError(
                f"trace {path} holds {len(values)} different {key} values: it is not one "
                "trial's trace; delete it and rerun its trial (snakemake -j2)"
            )
        keys[key] = values[0].item() if hasattr(values[0], "item") else values[0]
    for part in (*path.parent.parts, path.stem):
        key, sep, value = part.partition("=")
        if sep and key in keys and str(keys[key]) != value:
            raise TraceError(
                f"trace {path} holds {key} {keys[key]!r} but its path says {value!r}: it "
                "is another trial's file; delete it and rerun its trial (snakemake -j2)"
            )
    return keys


def check_settings(
    path: Path, meta: dict, expected: Mapping[str, object], noise: tuple[str, float]
) -> None:
    """Refuse a trace whose trial settings differ from those the run's config asks for.

    ``expected`` holds the strategy's settings as the pipeline passes them to the
    trial (n0, budget_fraction, base_seed, variance_stop, fit with its mode); only the
    keys it names are compared. ``noise`` is the surface file's (model, variance).
    """
    config = meta.get("gpal.trial_config", {})
    got = {**config, **{f"fit.{k}": v for k, v in config.get("fit", {}).items()}}
    wanted = {k: v for k, v in expected.items() if k != "fit"}
    wanted |= {f"fit.{k}": v for k, v in dict(expected.get("fit", {})).items()}  # type: ignore[call-overload]
    info = config.get("surface_info", {})
    got |= {"noise_model": info.get("noise_model"), "noise_variance": info.get("noise_variance")}
    wanted |= {"noise_model": noise[0], "noise_variance": noise[1]}
    for key, value in wanted.items():
        if got.get(key) != value:
            raise TraceError(
                f"trace {path} was run with {key}={got.get(key)!r}, but the run asks for "
                f"{value!r}: delete it and rerun its trial (snakemake -j2)"
            )


def build_database(
    trace_paths: Sequence[Path],
    surface_paths: Sequence[Path],
    out: Path,
    min_settled: int = MIN_SETTLED,
    expected: Mapping[str, Mapping[str, Mapping[str, object]]] | None = None,
) -> None:
    """Validate every trace, compute metrics, and write the database atomically to ``out``.

    Each trace's keys must match its path and appear once; with ``expected`` (strategy
    -> surface -> the settings its trials there are run with: the budget may differ by
    surface) every trace's settings must match, and its noise must match its surface
    file's. Any mismatch is a :class:`TraceError` naming
    the file, and ``out`` is left as it was.
    """
    out = Path(out)
    surfaces, cells, facts = _surface_tables([Path(p) for p in surface_paths])
    noise = {row.surface: (row.noise_model, row.noise_variance) for row in surfaces.itertuples()}
    trials, metric_rows, finals = [], [], []
    seen: dict[tuple, Path] = {}
    for path in map(Path, trace_paths):
        trace = read_trace(path)  # raises TraceError naming the file
        meta = read_metadata(path)
        keys = trial_keys(path, trace)
        key = tuple(keys.values())
        if key in seen:
            raise TraceError(
                f"trace {path} is the same trial as {seen[key]} ({keys}): pass each trial once"
            )
        seen[key] = path
        name = str(keys["surface"])
        if name not in facts:
            raise TraceError(f"trace {path} is for surface {name!r}, which has no surface file")
        if expected is not None:
            strategy = str(keys["strategy"])
            if strategy not in expected:
                raise TraceError(
                    f"trace {path} is of strategy {strategy!r}, which the run does not ask "
                    "for: remove it from the traces given"
                )
            if name not in expected[strategy]:
                raise TraceError(
                    f"trace {path} is of strategy {strategy!r} on surface {name!r}, which the "
                    "run does not ask for: remove it from the traces given"
                )
            check_settings(path, meta, expected[strategy][name], noise[name])
        trials.append({**_trial_row(path, meta), "budget": _budget(meta, facts[name])})
        metric_rows.append(trial_metrics(trace, facts[name], min_settled))
        final = _final_predictions(keys, meta)
        if final is not None:
            finals.append(final)
    if not trials:
        raise TraceError("no trace files were given: check the config's strategies and surfaces")
    tables = {
        "surfaces": surfaces,
        "surface_cells": cells,
        "trials": pd.DataFrame(trials),
        "metrics": metrics_table(metric_rows),
        "final_predictions": pd.concat(finals, ignore_index=True) if finals else None,
        "build": build_row(),
    }
    _write_verified(tables, [Path(p) for p in trace_paths], out)


def build_row() -> pd.DataFrame:
    """The ``build`` table: when (UTC) and by which DuckDB the database was written, so
    that what is derived from the database (the report's date) is a function of it."""

    built = pd.Timestamp.now(tz="UTC").tz_localize(None).floor("s")
    return pd.DataFrame([{"built_utc": built, "duckdb_version": duckdb.__version__}])


def _write_verified(tables: dict[str, pd.DataFrame | None], traces: list[Path], out: Path) -> None:
    """Write the tables to a new database beside ``out`` and rename it over ``out`` only
    once it is known to be complete.

    DuckDB writes the tables to its write-ahead log and folds that into the file at a
    checkpoint; the checkpoint it makes on closing fails without an error (on a full disk
    it leaves a file without tables, and renaming the file would lose the log). So the
    checkpoint is explicit, the file is reopened read-only and every table's row count
    compared with what was written, and only then is it fsynced and renamed. Any failure
    is a :class:`DatabaseError` (one line) and ``out`` stays as it was.
    """
    tmp = temporary_name(out, ".tmp")
    tmp.unlink()  # DuckDB refuses an empty file; the unique name is what was wanted
    wal = tmp.with_name(f"{tmp.name}.wal")
    files = ", ".join(f"'{p.resolve().as_posix()}'" for p in traces)
    # the paths hold key=value folders; their keys come from the files, not from the path;
    # files of older trace schema versions lack the newer columns (union_by_name)
    source = f"read_parquet([{files}], hive_partitioning = false, union_by_name = true)"
    try:
        with duckdb.connect(
            str(tmp), config={"storage_compatibility_version": STORAGE_VERSION}
        ) as con:
            horizons = con.execute(f"SELECT DISTINCT horizon FROM {source}").fetchall()
            levels = ", ".join(f"'{h}'" for h in horizon_order(h for (h,) in horizons))
            con.execute(f"CREATE TYPE {HORIZON_TYPE} AS ENUM ({levels})")
            for name, frame in tables.items():
                if frame is not None:
                    con.register("frame", frame)
                    con.execute(f"CREATE TABLE {name} AS SELECT {_columns(frame)} FROM frame")
                    con.unregister("frame")
            ordered = "surface, strategy, horizon, seed, step"
            columns = _trace_columns(con, source)
            con.execute(f"CREATE TABLE traces AS SELECT {columns} FROM {source} ORDER BY {ordered}")
            con.execute(f"CREATE VIEW trace_files AS SELECT {columns} FROM {source}")
            con.execute(sql("summary.sql"))
            con.execute(sql("compat.sql"))
            con.execute(sql("followup.sql"))
            counts = _row_counts(con)
            con.execute("CHECKPOINT")
        if wal.exists():
            raise DatabaseError(
                f"database {out}: DuckDB left its write-ahead log after the checkpoint; "
                "check the disk and rerun"
            )
        with duckdb.connect(str(tmp), read_only=True) as con:
            written = _row_counts(con)
            has_view = con.execute(
                "SELECT count(*) FROM duckdb_views() WHERE view_name = 'trace_files'"
            ).fetchone()
        if written != counts or has_view != (1,):
            raise DatabaseError(
                f"database {out}: the written file holds {written} rows per table, not "
                f"{counts}; check the disk and rerun (the previous database is untouched)"
            )
        commit(tmp, out)
    except duckdb.Error as err:
        raise _database_error(out, err) from None
    except OSError as err:
        raise write_error(out, err) from None
    finally:
        tmp.unlink(missing_ok=True)
        wal.unlink(missing_ok=True)


_ENUM_HORIZON = f"CAST(horizon AS {HORIZON_TYPE}) AS horizon"
#: DuckDB types of the trace columns a schema version added (absent from older files).
_DUCKDB_TYPES = {pa.float64(): "DOUBLE", pa.string(): "VARCHAR"}


def _trace_columns(con: duckdb.DuckDBPyConnection, source: str) -> str:
    """The select list that reads trace files as the current trace schema, in its order:
    a column no file holds (every file predates it) is NULL, ``horizon`` the ENUM."""
    present = {row[0] for row in con.execute(f"DESCRIBE SELECT * FROM {source}").fetchall()}
    items = []
    for field in TRACE_SCHEMA:
        if field.name == "horizon":
            items.append(_ENUM_HORIZON)
        elif field.name in present:
            items.append(field.name)
        else:
            items.append(f"CAST(NULL AS {_DUCKDB_TYPES[field.type]}) AS {field.name}")
    return ", ".join(items)


def _columns(frame: pd.DataFrame) -> str:
    """The select list that copies ``frame``, its ``horizon`` column cast to the ENUM."""
    return f"* REPLACE ({_ENUM_HORIZON})" if "horizon" in frame.columns else "*"


def _row_counts(con: duckdb.DuckDBPyConnection) -> dict[str, int]:
    """Rows per base table of the open database."""
    names = [row[0] for row in con.execute("SELECT table_name FROM duckdb_tables()").fetchall()]
    return {
        name: int(con.execute(f'SELECT count(*) FROM "{name}"').fetchone()[0])  # type: ignore[index]
        for name in sorted(names)
    }


class DatabaseError(ValueError):
    """The results database cannot be written or opened; the message says what to do."""


def _database_error(path: Path, err: Exception) -> DatabaseError:
    """One line for a DuckDB failure on ``path``: which problem, and what to do."""
    message = " ".join(str(err).split())
    if "No space left" in message or "Disk full" in message.lower():
        return DatabaseError(
            f"cannot write database {path} (no space left on device): free space on the "
            f"file system of {path.parent} and rerun; the previous database is untouched"
        )
    if "Could not set lock" in message:
        holder = re.search(r"held in (.*?) \(PID (\d+)\)", message)
        who = f"{holder.group(1)}, PID {holder.group(2)}" if holder else "another process"
        return DatabaseError(
            f"database {path} is locked by another process ({who}): close that connection "
            "(or open the database with read_only=True there) and rerun"
        )
    if "newer version of DuckDB" in message:
        found = re.search(r"version number (\d+).*?between (\d+) and (\d+)", message)
        which = (
            f" (storage version {found.group(1)}; this one reads {found.group(2)}-{found.group(3)})"
            if found
            else ""
        )
        return DatabaseError(
            f"database {path} was written by a newer DuckDB than this one ({duckdb.__version__})"
            f"{which}: rebuild it with `snakemake -j2` (it is derived from the traces), or "
            "open it with a DuckDB at least as new as the one that wrote it"
        )
    if "not a valid DuckDB database" in message:
        return DatabaseError(
            f"{path} is not a DuckDB database (or is damaged): delete it and rebuild it with "
            "`snakemake -j2` (it is derived from the traces)"
        )
    return DatabaseError(f"database {path}: {message}: rebuild it with `snakemake -j2`")


def connect_read_only(path: Path) -> duckdb.DuckDBPyConnection:
    """Open the results database for reading; a missing, foreign or locked file is a
    one-line :class:`DatabaseError` saying which and what to do."""
    path = Path(path)
    if not path.is_file():
        raise DatabaseError(
            f"database {path} does not exist: build it with `snakemake -j2` "
            "(or `gpal build-db`), or pass the path of an existing one"
        )
    try:
        return duckdb.connect(str(path), read_only=True)
    except duckdb.Error as err:
        raise _database_error(path, err) from None


#: A minimal style for the exported HTML tables (read inside ``snakemake --report``).
TABLE_STYLE = (
    "body{font-family:sans-serif;margin:1em}table{border-collapse:collapse;font-size:0.85em}"
    "th,td{border:1px solid #bbb;padding:0.2em 0.45em;text-align:right}th{background:#eee}"
)


def html_table_page(frame: pd.DataFrame, title: str, note: str) -> str:
    """A self-contained HTML page holding ``frame`` as a table, under a title and a note."""
    table = frame.to_html(index=False, float_format=lambda v: f"{v:.4g}", na_rep="", border=0)
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{title}</title>'
        f"<style>{TABLE_STYLE}</style></head><body><h1>{title}</h1><p>{note}</p>\n"
        f"{table}\n</body></html>\n"
    )


EXPORTS = {
    "summary": (
        "SELECT * FROM summary ORDER BY surface, strategy, horizon",
        "Per surface, strategy and horizon (numeric order): trials, convergence rate, and the "
        "median and interquartile range of each metric over converged trials.",
    ),
    "metrics": (
        "SELECT * FROM metrics ORDER BY surface, strategy, horizon, seed",
        "One row per trial: whether it converged, and its metrics (docs/algorithm.md "
        "'Metrics'); convergence metrics are empty for a trial that never converged.",
    ),
}


def export_summary(database: Path, out_dir: Path) -> list[Path]:
    """Write ``summary`` and ``metrics`` into ``out_dir``: ``summary.{csv,md,html}`` and
    ``metrics.{csv,html}`` (the HTML pages are what the Snakemake report shows); return
    the paths."""
    out_dir = Path(out_dir)
    with connect_read_only(database) as con:
        frames = {name: con.execute(query).df() for name, (query, _) in EXPORTS.items()}
    written = []
    for name, frame in frames.items():
        csv_path = out_dir / f"{name}.csv"
        with atomic_path(csv_path) as tmp:
            frame.to_csv(tmp, index=False)
        html_path = out_dir / f"{name}.html"
        write_text(html_path, html_table_page(frame, f"{name} table", EXPORTS[name][1]))
        written += [csv_path, html_path]
    md_path = out_dir / "summary.md"
    write_text(md_path, markdown_table(frames["summary"], ".4g") + "\n")
    return [*written, md_path]
