"""The trace schema: one row per sample, its columns in order with their types and what
each holds, and the version history of the layout.

Defined once here (pyarrow); :mod:`gpal.traces.storage` writes and reads traces of this schema,
:mod:`gpal.traces.checks` checks their content.
"""

from __future__ import annotations

import pyarrow as pa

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

#: Which code ran a trial, as its trial config's key ``implementation`` says: gpal, or the
#: authors' scripts run by :mod:`gpal.reference`. A trace without the key is gpal's.
GPAL, AUTHORS = "gpal", "authors"
#: Columns an authors' trace leaves null even where the script fitted a model: signals
#: gpal computes and the scripts do not. The scripts also fit no model on their last
#: sample, so that row has no model columns.
NOT_COMPUTED_BY_AUTHORS = ("loo_rmse", "nll", "jitter", "fit_seconds", "hp_change", "nlpd_ahead")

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
    "cell": "the grid cell sampled (gpal.data.grid.RAVEL_ORDER)",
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


#: Trace columns computed from the noiseless truth (or, for ``rmse_obs``, from the noisy
#: field at cells the rover never visited): no rover has them.
TRUTH_COLUMNS = ("y_true", "rmse_true", "rmse_obs", "rmse_local", "rmse_unvisited")

#: Trace columns a stopping rule may read (:class:`gpal.stopping.TruthFreeTrace`): where
#: the rover went and what it measured, and what its model says (variances, leave-one-out
#: error, hyperparameters, the truth-free signals of :mod:`gpal.trial.signals`, the
#: predicted minimum's cell).
SIGNAL_COLUMNS = (
    "step", "cell", "x1", "x2", "y_obs", "distance", "distance_cum", "distance_3d_cum",
    "var_mean", "var_max", "var_mean_local", "var_max_local", "loo_rmse",
    "mean_change", "hp_change", "nlpd_ahead", "constant", "noise", "outputscale",
    "lengthscale1", "lengthscale2", "nll", "jitter", "refit",
    "pred_argmin_cell", "pred_argmin_x1", "pred_argmin_x2",
)  # fmt: skip

#: Trace columns that are neither: the trial's keys, the phase label, the stop reason
#: (written after the rule has spoken) and timings (they differ between runs).
OTHER_COLUMNS = (*KEY_COLUMNS, "phase", "stop_reason", *TIMING_COLUMNS)


def trace_column_lines() -> list[str]:
    """One line per trace column, in schema order: its name, type, whether it may be null,
    and what it holds; results/README.md's ``trace-columns`` block is these lines."""
    return [
        f"`{field.name}` ({field.type}{', may be null' if field.nullable else ''}): "
        f"{COLUMN_DOCS[field.name]}"
        for field in TRACE_SCHEMA
    ]


def added_after(version: int) -> set[str]:
    """Columns a trace of schema ``version`` may lack: those later versions added."""
    return {name for v, names in ADDED_IN_VERSION.items() if v > version for name in names}
