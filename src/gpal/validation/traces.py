"""The paired gpal traces of both fit modes, and the per-trial metrics the rule compares.

Traces are found by path: ``{traces_dir}/fit={mode}/surface={s}/strategy=gpal/
horizon={h}/seed={n}.parquet``; a (surface, horizon, seed) counts only when both modes
ran it, so every comparison is paired by seed (same start cell and noise).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from gpal.database.metrics import MIN_SETTLED, SurfaceFacts, trial_metrics
from gpal.gp.schedule import MODES
from gpal.validation.rule import METRICS

TRACE_RE = re.compile(
    r"fit=(?P<mode>[^/]+)/surface=(?P<surface>[^/]+)/strategy=gpal/"
    r"horizon=(?P<horizon>[^/]+)/seed=(?P<seed>\d+)\.parquet$"
)


FactsLookup = Callable[[str], SurfaceFacts]


def index_traces(paths: Sequence[Path]) -> pd.DataFrame:
    """The keys of every path that follows the trace pattern (others are ignored)."""
    rows = []
    for path in sorted(Path(p) for p in paths):
        match = TRACE_RE.search(path.as_posix())
        if match and match["mode"] in MODES:
            rows.append({**match.groupdict(), "seed": int(match["seed"]), "path": path})
    return pd.DataFrame(rows, columns=["mode", "surface", "horizon", "seed", "path"])


def find_traces(traces_dir: Path) -> pd.DataFrame:
    """Every trace under ``traces_dir`` that follows the path pattern, with its keys."""
    return index_traces(list(Path(traces_dir).glob("fit=*/surface=*/strategy=gpal/*/*.parquet")))


def paired(index: pd.DataFrame) -> pd.DataFrame:
    """Only the (surface, horizon, seed) trials present in both modes: a paired design."""
    counts = index.groupby(["surface", "horizon", "seed"])["mode"].nunique()
    both = counts[counts == len(MODES)].index
    keyed = index.set_index(["surface", "horizon", "seed"])
    return keyed.loc[keyed.index.isin(both)].reset_index()


def facts_from_files(
    surface_files: Sequence[Path] = (),
    surfaces_dir: Path | None = None,
    raw_dir: Path | None = None,
) -> FactsLookup:
    """Surface facts from gridded surface files (listed, or ``{surfaces_dir}/{name}.parquet``),
    else built from the catalog (lunar surfaces need ``raw_dir``)."""
    from gpal.data.surfaces import CATALOG, build_surface, find_raw_files
    from gpal.database.build import surface_facts
    from gpal.traces.storage import read_surface

    listed = {read_surface(Path(p)).name: Path(p) for p in surface_files}
    cache: dict[str, SurfaceFacts] = {}

    def lookup(name: str) -> SurfaceFacts:
        if name not in cache:
            if name in listed:
                surface = read_surface(listed[name])
            elif surfaces_dir is not None:
                surface = read_surface(Path(surfaces_dir) / f"{name}.parquet")
            else:
                spec = CATALOG[name]
                lunar = spec.is_raster and raw_dir is not None
                raw = find_raw_files(Path(raw_dir), spec) if lunar else None  # type: ignore[arg-type]
                surface = build_surface(spec, raw)
            cache[name] = surface_facts(surface)
        return cache[name]

    return lookup


def metrics_of(
    index: pd.DataFrame, facts: FactsLookup, min_settled: int = MIN_SETTLED
) -> pd.DataFrame:
    """One row per trace: its mode and keys plus the compared metrics."""
    from gpal.traces.storage import read_trace

    rows = []
    for entry in index.itertuples(index=False):
        trace = read_trace(entry.path)
        result = trial_metrics(trace, facts(entry.surface), min_settled)
        row = {"mode": entry.mode, "surface": entry.surface, "horizon": entry.horizon}
        row["seed"] = entry.seed
        row.update({name: result[name] for name in METRICS})
        row["converged"] = float(bool(result["converged"]))
        rows.append(row)
    frame = pd.DataFrame(rows, columns=["mode", "surface", "horizon", "seed", *METRICS])
    return frame.astype({name: float for name in METRICS})


def read_tables(paths: Sequence[Path]) -> pd.DataFrame:
    frames = [pq.read_table(p).to_pandas() for p in paths]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def first_divergence(paper: np.ndarray, fast: np.ndarray) -> float:
    """The 1-based sample at which the fast path first visits another cell than the paper
    path, or NaN when the paths are identical."""
    common = min(len(paper), len(fast))
    differ = np.flatnonzero(paper[:common] != fast[:common])
    if differ.size:
        return float(differ[0] + 1)
    return float("nan") if len(paper) == len(fast) else float(common + 1)


def path_agreement(index: pd.DataFrame) -> pd.DataFrame:
    """Per paired trial: its length and the sample at which the two paths part (NaN: never).

    This explains the verdict: the modes share every fit up to ``dense_until``, so their
    paths agree there, and part soon after the first step the fast mode does not refit."""
    rows = []
    for (surface, horizon, seed), group in paired(index).groupby(["surface", "horizon", "seed"]):
        cells = {
            entry.mode: pq.read_table(entry.path, columns=["cell"])["cell"].to_numpy()
            for entry in group.itertuples(index=False)
        }
        rows.append(
            {
                "surface": surface,
                "horizon": horizon,
                "seed": seed,
                "samples": len(cells["paper"]),
                "parts_at": first_divergence(cells["paper"], cells["fast"]),
            }
        )
    return pd.DataFrame(rows, columns=["surface", "horizon", "seed", "samples", "parts_at"])
