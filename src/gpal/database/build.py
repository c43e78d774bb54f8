"""Build ``results/gpal.duckdb`` from the declared trace and surface files: check every
trace and tabulate what the database holds.

Tables computed here: ``surfaces`` (facts per surface), ``surface_cells`` (every cell's
truth and elevation), ``trials`` (one row per trial with its configuration), ``metrics``
(one row per trial, :func:`gpal.database.metrics.trial_metrics`), ``final_predictions`` (the last
model's mean and variance per cell) and ``build`` (when and by which DuckDB).
:func:`gpal.database.write.write_verified` writes them, together with ``traces`` (every
trace row, copied from the trace files), the ``trace_files`` view that reads the trace
files themselves, the view ``trace_steps`` (per-trial running sums,
``sql/trace_steps.sql``), ``summary`` (``sql/summary.sql``), ``compat_metrics`` (what the
authors' scripts measured, ``sql/compat.sql``) and the view ``followup_metrics`` (the
follow-up study's per-trial metrics, ``sql/followup.sql``).

The file is self-contained: every table, ``traces`` included, is stored in it, so it
opens from any directory and can be copied or shared as one file; the Parquet traces
stay the source of truth (the database is rebuilt from them) and ``trace_files`` reads
them where they lie. Reading it is :mod:`gpal.database.read`, exporting its tables
:mod:`gpal.database.export`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd

from gpal.config.settings import sample_budget
from gpal.data.surfaces import Surface
from gpal.database.metrics import MIN_SETTLED, SurfaceFacts, metrics_table, trial_metrics
from gpal.database.write import write_verified
from gpal.traces.checks import trace_problem
from gpal.traces.schema import GPAL, KEY_COLUMNS
from gpal.traces.storage import TraceError, read_metadata, read_surface, read_trace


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


#: The types of the trials columns that every trial of a run may leave null (no stopping
#: rule, no timing, no git checkout), so that none is NULL-typed in the database.
TRIAL_TYPES = {
    "variance_stop": "float64",
    "stop_rule": "string",
    "loop_cpu_seconds": "float64",
    "gpal_version": "string",
    "git_commit": "string",
}


def _trial_row(path: Path, meta: dict) -> dict[str, object]:
    config = meta.get("gpal.trial_config", {})
    fit = config.get("fit", {})
    return {
        **{key: config.get(key) for key in KEY_COLUMNS},
        # which code ran the trial: gpal, or the authors' scripts (gpal.reference); traces
        # written before the key existed are gpal's
        "implementation": config.get("implementation", GPAL),
        "fit_mode": fit.get("mode"),
        "fit_settings": str(fit),
        "base_seed": config.get("base_seed"),
        "n0": config.get("n0"),
        "budget_fraction": config.get("budget_fraction"),
        "variance_stop": config.get("variance_stop"),
        "stop_rule": config.get("stop"),
        # the trial loop's CPU seconds (null for traces written before it was recorded)
        "loop_cpu_seconds": (meta.get("gpal.timing") or {}).get("cpu_seconds"),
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
) -> dict[str, int]:
    """Validate every trace, compute metrics, and write the database atomically to ``out``;
    return the rows of each of its tables.

    Each trace must pass the trace checks (:func:`gpal.traces.checks.trace_problem`, what
    `gpal check-traces` checks), its keys must match its path and appear once; with
    ``expected`` (strategy -> surface -> the settings its trials there are run with: the
    budget may differ by surface) every trace's settings must match, and its noise must
    match its surface file's. Any mismatch is a :class:`TraceError` naming
    the file, and ``out`` is left as it was.
    """
    out = Path(out)
    surfaces, cells, facts = _surface_tables([Path(p) for p in surface_paths])
    noise = {row.surface: (row.noise_model, row.noise_variance) for row in surfaces.itertuples()}
    truths = {name: group.truth.to_numpy() for name, group in cells.groupby("surface")}
    trials, metric_rows, finals = [], [], []
    seen: dict[tuple, Path] = {}
    for path in map(Path, trace_paths):
        problem = trace_problem(path)  # what `gpal check-traces` refuses, refused here too
        if problem is not None:
            raise TraceError(problem)
        trace = read_trace(path)  # raises TraceError naming the file
        meta = read_metadata(path)
        keys = trial_keys(path, trace)
        name = str(keys["surface"])
        if name not in facts:
            raise TraceError(f"trace {path} is for surface {name!r}, which has no surface file")
        check_truth(path, trace, name, truths[name])
        key = tuple(keys.values())
        if key in seen:
            raise TraceError(
                f"trace {path} is the same trial as {seen[key]} ({keys}): pass each trial once"
            )
        seen[key] = path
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
        "surface_cells": cells.astype({"elevation": "float64"}),
        "trials": pd.DataFrame(trials).astype(TRIAL_TYPES),
        "metrics": metrics_table(metric_rows),
        "final_predictions": pd.concat(finals, ignore_index=True) if finals else None,
        "build": build_row(),
    }
    return write_verified(tables, [Path(p) for p in trace_paths], out)


def check_truth(path: Path, trace: pd.DataFrame, surface: str, truth: np.ndarray) -> None:
    """A trace's noiseless values must be its surface's at the cells it visited: a trace
    run on another map (a crop centred elsewhere, another raster) with the same settings
    is refused, one line naming the file, the first step that differs and the fix."""
    cells = trace["cell"].to_numpy()
    if cells.size and (cells.min() < 0 or cells.max() >= truth.size):
        raise TraceError(
            f"trace {path} holds cells outside {surface}'s {truth.size}: rerun its trial"
        )
    ours = truth[cells]
    scale = max(float(np.nanmax(np.abs(truth))), 1.0)
    differ = ~np.isclose(trace["y_true"].to_numpy(dtype=float), ours, rtol=0.0, atol=1e-9 * scale)
    if differ.any():
        k = int(np.flatnonzero(differ)[0])
        raise TraceError(
            f"trace {path} was run on another map than surface {surface}: its truth differs "
            f"at {int(differ.sum())} of its {cells.size} cells (first at step {k}, cell "
            f"{cells[k]}: {trace['y_true'].iloc[k]:.6g} against {ours[k]:.6g}); rerun its "
            "trial on this surface or pass the surface it was run on"
        )


def build_row() -> pd.DataFrame:
    """The ``build`` table: when (UTC) and by which DuckDB the database was written, so
    that what is derived from the database (the report's date) is a function of it."""

    built = pd.Timestamp.now(tz="UTC").tz_localize(None).floor("s")
    return pd.DataFrame([{"built_utc": built, "duckdb_version": duckdb.__version__}])
