"""CPU seconds per sample of gpal and of the authors' scripts on the same design.

Both are the CPU time of the trial loop alone (gpal: ``run_trial``; the scripts: the
statements of the policy, their figures off unless the run kept them), from the traces'
``gpal.timing`` metadata (column ``trials.loop_cpu_seconds``), over the trial's samples.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import duckdb
import pandas as pd

from gpal.reference.compare import ranked
from gpal.studies.verdicts import Config

PER_TRIAL_SQL = """
SELECT t.surface, t.strategy, t.horizon, t.seed,
       any_value(t.loop_cpu_seconds) / count(*) AS cpu_per_sample
FROM trials t JOIN trace_steps s USING (surface, strategy, horizon, seed)
WHERE t.loop_cpu_seconds IS NOT NULL
GROUP BY t.surface, t.strategy, t.horizon, t.seed
"""


def cpu_per_sample(con: duckdb.DuckDBPyConnection) -> pd.DataFrame:
    """One row per trial that recorded its loop's CPU: its CPU seconds per sample."""
    frame = con.execute(PER_TRIAL_SQL).df()
    frame["horizon"] = frame["horizon"].astype(str)
    return frame


def speed_table(
    gpal: pd.DataFrame,
    authors: pd.DataFrame,
    label: Callable[[Config], str],
    order: Sequence[Config] = (),
) -> pd.DataFrame:
    """Per surface and policy both ran, in the study's order (``order``): median CPU
    seconds per sample of each (trials in brackets) and the scripts' over gpal's."""
    keys = ["surface", "strategy", "horizon"]
    ours = gpal.groupby(keys).cpu_per_sample.agg(["median", "size"])
    theirs = authors.groupby(keys).cpu_per_sample.agg(["median", "size"])
    both = ours.join(theirs, lsuffix="_gpal", rsuffix="_authors", how="inner").reset_index()
    configs = list(zip(both.strategy, both.horizon, strict=True))
    position = {c: k for k, c in enumerate(ranked(configs, order))}
    rank = [(s, position[c]) for s, c in zip(both.surface, configs, strict=True)]
    both = both.iloc[sorted(range(len(both)), key=rank.__getitem__)].reset_index(drop=True)
    return pd.DataFrame(
        {
            "surface": both.surface,
            "policy": [label((s, h)) for s, h in zip(both.strategy, both.horizon, strict=True)],
            "gpal CPU s / sample": [
                f"{m:.3g} ({n})" for m, n in zip(both.median_gpal, both.size_gpal, strict=True)
            ],
            "scripts CPU s / sample": [
                f"{m:.3g} ({n})"
                for m, n in zip(both.median_authors, both.size_authors, strict=True)
            ],
            "scripts / gpal": (both.median_authors / both.median_gpal).round(2),
        }
    )
