"""Turn what a run of the authors' script left (:class:`~.harness.ScriptRun`) into one gpal
trace per policy, on gpal's grid of the same surface.

Every column is computed by gpal's definitions from the script's own samples and
models: ``rmse_true`` is the RMSE of the script's posterior mean over all valid cells
against the noiseless truth, distances are Euclidean steps along the script's sample
order, and so on (docs/reference.md). The script's own RMSE per model (over unvisited
cells, D3) is kept in the metadata beside it. A row has model columns when the script
fitted a model on exactly the samples up to it; the script never fits one on its last
sample, so that row has none. Signals gpal computes and the scripts do not (LOO RMSE,
NLL, jitter, fit time, hyperparameter change, one-step-ahead NLPD) are null.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from gpal.data.surfaces import Surface
from gpal.reference.harness import ModelRecord, PolicyRun, ScriptRun
from gpal.reference.scripts import Policy, Script
from gpal.traces.schema import AUTHORS, NOT_COMPUTED_BY_AUTHORS


class ReferenceReadError(ValueError):
    """The script's run does not match gpal's surface; one line naming the mismatch."""


def cell_map(run: ScriptRun, surface: Surface, tolerance: float = 1e-6) -> np.ndarray:
    """gpal's cell for each of the script's cells, matched by coordinates (the script's
    lunar grid is centred on its crop centre, gpal's is not: the corners are aligned),
    and checked: the script's noiseless truth must be gpal's at every matched cell."""
    ours = surface.grid.coords
    dx = surface.grid.dx
    shift = ours.min(axis=0) - run.coords.min(axis=0)
    lattice = {tuple(k): cell for cell, k in enumerate(np.rint(ours / dx).astype(np.int64))}
    keys = np.rint((run.coords + shift) / dx).astype(np.int64)
    off_lattice = np.abs((run.coords + shift) / dx - keys).max(initial=0.0)
    cells = np.array([lattice.get(tuple(k), -1) for k in keys])
    if off_lattice > 1e-6 or (cells < 0).any() or len(set(cells)) != len(cells):
        raise ReferenceReadError(
            f"the script's grid ({len(cells)} cells) is not gpal's grid of {surface.name} "
            f"({surface.size} cells, dx {dx}): run the script's surface on its gpal twin"
        )
    truth = surface.truth[cells]
    scale = max(float(np.nanmax(np.abs(surface.truth))), 1.0)
    worst = float(np.nanmax(np.abs(truth - run.truth)))
    if not worst <= tolerance * scale:
        raise ReferenceReadError(
            f"the script's truth differs from gpal's {surface.name} by up to {worst:.3g} at "
            "matched cells: the script ran another surface (check the crop and the DEM)"
        )
    return cells


def _models_by_size(run: ScriptRun, suffix: str) -> dict[int, tuple[ModelRecord, float]]:
    """The policy's last model for each training-set size, with the seconds until the
    script's next model (its step time)."""
    records = run.models
    out: dict[int, tuple[ModelRecord, float]] = {}
    for k, record in enumerate(records):
        if record.policy != suffix or record.mean is None:
            continue
        end = records[k + 1].created if k + 1 < len(records) else record.created
        out[record.n_train] = (record, max(end - record.created, 0.0))
    return out


def _rmse(a: np.ndarray, b: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean((a - b) ** 2))) if a.size else None


def policy_trace(
    run: ScriptRun,
    policy: Policy,
    surface: Surface,
    seed: int,
    cells: np.ndarray,
    blind: bool = False,
) -> pd.DataFrame:
    """One policy's samples as a gpal trace (rows in the script's sample order); a
    ``blind`` script's run that took its whole path ends with ``path_end``, as gpal's
    science-blind trials do."""
    done: PolicyRun = run.policies[policy.suffix]
    order = np.asarray(done.order, dtype=np.int64)
    ours = cells[order]
    # the script's cells in gpal's order, to lay its per-cell vectors onto gpal's grid
    script_of = np.full(surface.size, -1, dtype=np.int64)
    script_of[cells] = np.arange(cells.size)
    valid = np.isfinite(surface.truth)
    on_grid = script_of[valid]
    truth = surface.truth[valid]
    targets = done.targets[on_grid]
    models = _models_by_size(run, policy.suffix)
    horizon = None if policy.horizon == "global" else int(policy.horizon)
    coords = surface.grid.coords
    elevation = surface.elevation
    rows: list[dict[str, object]] = []
    distance_cum = distance_3d = 0.0
    previous_mean: np.ndarray | None = None
    n0 = min(models) if models else len(order)
    for step, cell in enumerate(ours):
        step_length = 0.0
        if step:
            step_length = float(np.hypot(*(coords[cell] - coords[ours[step - 1]])))
            if elevation is not None:
                rise = elevation[cell] - elevation[ours[step - 1]]
                distance_3d += math.hypot(step_length, rise)
        distance_cum += step_length
        row: dict[str, object] = {
            "surface": surface.name,
            "strategy": policy.strategy,
            "horizon": policy.horizon,
            "seed": seed,
            "step": step,
            "phase": "init" if step < n0 else "explore",
            "cell": int(cell),
            "x1": float(coords[cell, 0]),
            "x2": float(coords[cell, 1]),
            "y_obs": float(done.targets[order[step]]),
            "y_true": float(surface.truth[cell]),
            "distance": step_length,
            "distance_cum": distance_cum,
            "distance_3d_cum": distance_3d if elevation is not None else None,
            "refit": False,
            "step_seconds": 0.0,
        }
        if step + 1 in models:
            record, seconds = models[step + 1]
            mean = record.mean[on_grid]  # type: ignore[index]
            variance = record.variance[on_grid]  # type: ignore[index]
            visited = np.zeros(surface.size, dtype=bool)
            visited[ours[: step + 1]] = True
            unvisited = ~visited[valid]
            local = np.zeros(surface.size, dtype=bool)
            local[surface.grid.within(int(cell), horizon)] = True
            local = local[valid]
            argmin = int(np.flatnonzero(valid)[int(np.argmin(mean))])
            row |= {
                "rmse_true": _rmse(mean, truth),
                "rmse_obs": _rmse(mean, targets),
                "rmse_local": _rmse(mean[local], truth[local]),
                "rmse_unvisited": _rmse(mean[unvisited], truth[unvisited]),
                "var_mean": float(variance.mean()),
                "var_max": float(variance.max()),
                "var_mean_local": float(variance[local].mean()),
                "var_max_local": float(variance[local].max()),
                "mean_change": None
                if previous_mean is None
                else float(np.sqrt(np.mean((mean - previous_mean) ** 2))),
                **record.hyper,
                "refit": True,
                "pred_argmin_cell": argmin,
                "pred_argmin_x1": float(coords[argmin, 0]),
                "pred_argmin_x2": float(coords[argmin, 1]),
                "step_seconds": seconds,
            }
            previous_mean = mean
        rows.append(row)
    if rows:
        end = done.end if done.end in ("budget", "stall") else "error"
        rows[-1]["stop_reason"] = "path_end" if blind and end == "budget" else end
    frame = pd.DataFrame(rows)
    for name in NOT_COMPUTED_BY_AUTHORS:
        frame[name] = None
    return frame


def n0_of(run: ScriptRun, suffix: str) -> int:
    """The policy's initial samples: the size of its first model's training set (the
    scripts de-duplicate their 11-cell walk, D5, so it varies by seed)."""
    sizes = [m.n_train for m in run.models if m.policy == suffix]
    return min(sizes) if sizes else len(run.policies[suffix].order)


def reference_traces(
    run: ScriptRun, about: dict[str, object], spec: Script, surface: Surface
) -> dict[str, tuple[pd.DataFrame, dict[str, object]]]:
    """Per policy suffix, its trace and the trial settings stored with it: the keys, n0
    and budget as the script ran them, and what ran (``implementation: authors``)."""
    cells = cell_map(run, surface)
    seed = int(about["seed"])  # type: ignore[call-overload]
    out = {}
    for policy in spec.policies:
        done = run.policies[policy.suffix]
        n0 = n0_of(run, policy.suffix)
        config = {
            "surface": surface.name,
            "strategy": policy.strategy,
            "horizon": policy.horizon,
            "seed": seed,
            "base_seed": about["base_seed"],
            "n0": n0,
            "budget_fraction": None,
            # a blind script's budget is its path; the others' n0 plus their loop
            "budget_samples": run.planned_samples if spec.blind else n0 + run.planned_samples,
            "variance_stop": None,
            "fit": {"mode": AUTHORS},
            "surface_info": surface.describe(),
            "implementation": AUTHORS,
            "reference": {
                **about,
                "policy": policy.label,
                "suffix": policy.suffix,
                "end": done.end,
                "samples": len(done.order),
                "cpu_seconds": done.cpu_seconds,
                "wall_seconds": done.wall_seconds,
                "script_cpu_seconds": run.cpu_seconds,
                "script_rmse": done.script_rmse,
            },
        }
        trace = policy_trace(run, policy, surface, seed, cells, blind=spec.blind)
        out[policy.suffix] = (trace, config)
    return out
