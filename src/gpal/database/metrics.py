"""Per-trial metrics from a trace (docs/algorithm.md "Metrics"), as pure functions of tables.

With e_k the global RMSE after the k-th fitted model (k = 0 at n0 samples, K last):
band = 0.02 (e_0 - e_K); the settle index s is the smallest k with |e_j - e_K| <= band
for all j >= k; the trial converged if e_0 > e_K and at least ``min_settled`` models
lie in [s, K].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

BAND_FRACTION = 0.02
MIN_SETTLED = 10
#: A trial *found the minimum* when the last model's predicted minimum lies within this
#: distance of the truth's (grid coordinates: in practice on the same cell, distance 0).
FOUND_MINIMUM_TOLERANCE = 1e-9


#: Column types of the ``metrics`` table (nullable where a trial may lack the value).
METRIC_TYPES: dict[str, str] = {
    "surface": "string",
    "strategy": "string",
    "horizon": "string",
    "seed": "Int64",
    "samples_total": "Int64",
    "distance_total": "Float64",
    "models": "Int64",
    "converged": "boolean",
    "settle_index": "Int64",
    "samples_to_converge": "Int64",
    "fraction_to_converge": "Float64",
    "distance_to_converge": "Float64",
    "rmse_at_converge": "Float64",
    "nrmse_at_converge": "Float64",
    "e_c": "Float64",
    "e0": "Float64",
    "ef": "Float64",
    "e0_over_ef": "Float64",
    "final_rmse": "Float64",
    "final_nrmse": "Float64",
    "min_error": "Float64",
    "found_minimum": "boolean",
    "loo_converged": "boolean",
    "loo_samples_to_converge": "Int64",
    "loo_distance_to_converge": "Float64",
}


def metrics_table(rows: list[dict[str, object]]) -> pd.DataFrame:
    """Rows of :func:`trial_metrics` as a typed table (stable column types even when a
    column is all null, e.g. when no trial converged)."""
    frame = pd.DataFrame(rows, columns=list(METRIC_TYPES))
    return frame.astype(METRIC_TYPES)


@dataclass(frozen=True)
class SurfaceFacts:
    """What metrics need to know about the surface beyond the trace."""

    cells: int
    truth_min: float
    truth_max: float
    argmin_x1: float
    argmin_x2: float
    dx: float  # grid spacing, the unit of a horizon and of a distance margin

    @property
    def truth_range(self) -> float:
        return self.truth_max - self.truth_min


@dataclass(frozen=True)
class Settling:
    """The 2 % settling analysis of one error curve."""

    converged: bool
    settle_index: int | None  # k of the first model that stays in the band (None if never)
    e0: float
    ef: float
    band_fraction: float = BAND_FRACTION

    @property
    def band(self) -> float:
        return self.band_fraction * (self.e0 - self.ef)


def settle(
    errors: np.ndarray, min_settled: int = MIN_SETTLED, band_fraction: float = BAND_FRACTION
) -> Settling:
    """Apply the settling rule to ``errors`` = (e_0, ..., e_K), with a band of
    ``band_fraction`` (e_0 - e_K) (the metrics use 2 %; a stopping rule may differ)."""
    e = np.asarray(errors, dtype=np.float64)
    if e.size == 0 or not np.all(np.isfinite(e)):
        return Settling(False, None, float("nan"), float("nan"), band_fraction)
    e0, ef = float(e[0]), float(e[-1])
    band = band_fraction * (e0 - ef)
    if band <= 0:
        return Settling(False, None, e0, ef, band_fraction)
    outside = np.flatnonzero(np.abs(e - ef) > band)
    s = int(outside[-1]) + 1 if outside.size else 0
    return Settling(e.size - s >= min_settled, s, e0, ef, band_fraction)


def _at(models: pd.DataFrame, settling: Settling, column: str) -> float | None:
    if not settling.converged or settling.settle_index is None:
        return None
    return float(models[column].iloc[settling.settle_index])


def trial_metrics(
    trace: pd.DataFrame, facts: SurfaceFacts, min_settled: int = MIN_SETTLED
) -> dict[str, object]:
    """One metrics row for one trial's trace (rows ordered by ``step``)."""
    trace = trace.sort_values("step")
    models = trace[trace["rmse_true"].notna()].reset_index(drop=True)
    truth = settle(models["rmse_true"].to_numpy(), min_settled)
    loo = settle(models["loo_rmse"].to_numpy(), min_settled)
    last = models.iloc[-1] if len(models) else None
    samples = _at(models, truth, "step")
    loo_samples = _at(models, loo, "step")
    rmse_c = _at(models, truth, "rmse_true")
    min_error = (
        float(
            np.hypot(
                last["pred_argmin_x1"] - facts.argmin_x1, last["pred_argmin_x2"] - facts.argmin_x2
            )
        )
        if last is not None
        else None
    )
    keys = trace.iloc[0]
    return {
        "surface": keys["surface"],
        "strategy": keys["strategy"],
        "horizon": keys["horizon"],
        "seed": int(keys["seed"]),
        "samples_total": len(trace),
        "distance_total": float(trace["distance_cum"].iloc[-1]),
        "models": len(models),
        "converged": truth.converged,
        "settle_index": truth.settle_index if truth.converged else None,
        "samples_to_converge": None if samples is None else int(samples) + 1,
        "fraction_to_converge": None if samples is None else (samples + 1) / facts.cells,
        "distance_to_converge": _at(models, truth, "distance_cum"),
        "rmse_at_converge": rmse_c,
        "nrmse_at_converge": None if rmse_c is None else rmse_c / facts.truth_range,
        "e_c": truth.ef + truth.band if len(models) else None,
        "e0": truth.e0,
        "ef": truth.ef,
        "e0_over_ef": truth.e0 / truth.ef if len(models) and truth.ef > 0 else None,
        "final_rmse": truth.ef,
        "final_nrmse": truth.ef / facts.truth_range if len(models) else None,
        "min_error": min_error,
        "found_minimum": min_error is not None and abs(min_error) < FOUND_MINIMUM_TOLERANCE,
        "loo_converged": loo.converged,
        "loo_samples_to_converge": None if loo_samples is None else int(loo_samples) + 1,
        "loo_distance_to_converge": _at(models, loo, "distance_cum"),
    }
