"""The speed benchmark's numbers from its measurements: time per step by block of
samples, the equivalence check of section (e), the import time per package (f), and
each speed target with whether it is met (checked and reported, never asserted).

The measurements come from :mod:`gpal.benchmarks.speed_run`; :mod:`speed_report`
writes them as Markdown.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from gpal.validation.traces import first_divergence

#: The speed targets of the project, checked and reported (never asserted).
TARGET_SPEEDUP = 20.0
TARGET_PAPER_S_PER_SAMPLE = 0.5
TARGET_TOWNSEND_SECONDS = 15.0
TARGET_PEAK_RSS_MB = 1024.0
BLOCK = 100  # samples per row of the time-per-step table


class SpeedBenchError(ValueError):
    """A speed-benchmark input that cannot be read, with the fix (one line)."""


@dataclass(frozen=True)
class TrialRun:
    """One ``gpal trial`` subprocess: what ran, how long, how much memory."""

    surface: str
    strategy: str
    horizon: str
    seed: int
    fit: str
    samples: int
    refits: int
    wall_seconds: float
    trial_seconds: float  # sum of step_seconds: the trial loop alone
    fit_seconds: float  # sum of fit_seconds: GP updates (refits and exact appends)
    refit_seconds: float  # fit_seconds of the steps that refitted hyperparameters
    peak_rss_mb: float

    @property
    def seconds_per_sample(self) -> float:
        return self.trial_seconds / max(self.samples, 1)


def import_seconds(importtime_log: str) -> dict[str, float]:
    """Seconds spent importing each top-level package, from ``python -X importtime`` output
    (the self time of every module, summed by the first part of its dotted name)."""
    totals: dict[str, float] = {}
    for line in importtime_log.splitlines():
        if not line.startswith("import time:"):
            continue
        fields = line[len("import time:") :].split("|")
        if len(fields) != 3 or not fields[0].strip().isdigit():
            continue  # the header line
        package = fields[2].strip().split(".")[0]
        totals[package] = totals.get(package, 0.0) + int(fields[0]) / 1e6
    return dict(sorted(totals.items(), key=lambda item: -item[1]))


def step_table(trace: pd.DataFrame, block: int = BLOCK) -> pd.DataFrame:
    """Time per step by block of samples.

    Columns: mean step time; mean exact-append update (steps without a refit); total
    refit time; mean time outside the GP update (strategy, trace row); block total.
    """
    frame = trace.sort_values("step").reset_index(drop=True)
    frame["samples"] = frame["step"] + 1
    frame["block"] = (frame["step"] // block) * block
    frame["has_model"] = frame["fit_seconds"].notna()
    frame["refit"] = frame["refit"].fillna(False).astype(bool)
    frame["fit_seconds"] = frame["fit_seconds"].fillna(0.0)
    frame["other_seconds"] = frame["step_seconds"] - frame["fit_seconds"]
    frame["append_seconds"] = frame["fit_seconds"].where(~frame["refit"] & frame["has_model"])
    frame["refit_seconds"] = frame["fit_seconds"].where(frame["refit"], 0.0)
    grouped = frame.groupby("block")
    table = pd.DataFrame(
        {
            "samples_from": grouped["samples"].min(),
            "samples_to": grouped["samples"].max(),
            "refits": grouped["refit"].sum().astype(int),
            "mean_step_ms": grouped["step_seconds"].mean() * 1e3,
            "mean_append_ms": grouped["append_seconds"].mean() * 1e3,
            "refit_seconds_total": grouped["refit_seconds"].sum(),
            "mean_other_ms": grouped["other_seconds"].mean() * 1e3,
            "block_seconds": grouped["step_seconds"].sum(),
        }
    ).reset_index(drop=True)
    table["cumulative_seconds"] = table["block_seconds"].cumsum()
    return table


def read_grid_seconds(path: Path | None) -> dict[str, object] | None:
    """The pipeline's measured full-grid wall time: JSON with ``seconds`` (and any notes,
    e.g. ``fit_mode`` and ``commit``, which the report prints beside it), or a number."""
    if path is None:
        return None
    text = Path(path).read_text().strip()
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        raise SpeedBenchError(
            f"{path} is neither JSON nor a number: write the grid's seconds, or a JSON "
            "object with 'seconds' (as `gpal bench grid` does)"
        ) from None
    record = value if isinstance(value, dict) else {"seconds": value}
    if not isinstance(record.get("seconds"), int | float):
        raise SpeedBenchError(
            f"{path} has no numeric 'seconds': write the grid's seconds (as `gpal bench grid` does)"
        )
    return {**record, "source": str(path)}


def equivalence(paper: pd.DataFrame, every_step: pd.DataFrame) -> dict[str, object]:
    """(e): does fast mode refitting at every step retrace paper mode's trial?"""
    parts_at = first_divergence(paper["cell"].to_numpy(), every_step["cell"].to_numpy())
    same = bool(np.isnan(parts_at))
    rmse = np.abs(paper["rmse_true"].to_numpy() - every_step["rmse_true"].to_numpy())
    return {
        "same_path": same,
        "parts_at_sample": None if same else parts_at,
        "max_abs_rmse_difference": float(np.nanmax(rmse)) if same else None,
    }


def targets(paper: TrialRun, fast: TrialRun, town: TrialRun, runs: Sequence[TrialRun]) -> dict:
    """Each speed target with the measured value and whether it is met."""
    speedup = paper.trial_seconds / fast.trial_seconds
    peak = max(r.peak_rss_mb for r in runs)
    return {
        "fast_speedup_trial_loop": _target(speedup, ">=", TARGET_SPEEDUP),
        "fast_speedup_wall": _target(paper.wall_seconds / fast.wall_seconds, ">=", TARGET_SPEEDUP),
        "paper_seconds_per_sample": _target(
            paper.seconds_per_sample, "<=", TARGET_PAPER_S_PER_SAMPLE
        ),
        "townsend_fast_trial_seconds": _target(town.trial_seconds, "<=", TARGET_TOWNSEND_SECONDS),
        "townsend_fast_wall_seconds": _target(town.wall_seconds, "<=", TARGET_TOWNSEND_SECONDS),
        "peak_rss_mb": _target(peak, "<=", TARGET_PEAK_RSS_MB),
    }


def _target(value: float, op: str, bound: float) -> dict[str, object]:
    met = value >= bound if op == ">=" else value <= bound
    return {"value": value, "target": f"{op} {bound:g}", "met": bool(met)}
