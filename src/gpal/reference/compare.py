"""gpal and the authors' scripts side by side on the same design: per surface and policy
the spread of each metric over the trials of each implementation."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import pandas as pd

from gpal.strategies.horizons import horizon_key
from gpal.studies.pages import Part
from gpal.studies.verdicts import Config, Results


def ranked(configs: Iterable[Config], order: Sequence[Config]) -> list[Config]:
    """``configs`` in a study's own order (``order``), then any other by strategy and
    horizon."""
    rank = {c: k for k, c in enumerate(order)}
    return sorted(set(configs), key=lambda c: (rank.get(c, len(rank)), c[0], horizon_key(c[1])))


def spread(values: pd.Series) -> str:
    """'median [q1, q3] (n=...)' of one configuration's trial values ("none" if empty)."""
    v = values.dropna().astype(float)
    if v.empty:
        return "none"
    q1, q3 = v.quantile(0.25), v.quantile(0.75)
    return f"{v.median():.3g} [{q1:.3g}, {q3:.3g}] (n={v.size})"


def side_by_side(
    gpal: Results,
    authors: Results,
    metrics: Sequence[str],
    label: Callable[[Config], str],
    order: Sequence[Config] = (),
) -> dict[str, pd.DataFrame]:
    """Per surface both ran, one row per policy the scripts ran and metric: median, IQR
    and n of the per-trial values for gpal and for the authors' scripts."""
    tables = {}
    for surface in sorted(set(gpal.trials.surface) & set(authors.trials.surface)):
        theirs = authors.trials[authors.trials.surface == surface]
        configs = zip(theirs.strategy.astype(str), theirs.horizon.astype(str), strict=True)
        rows = [
            {
                "policy": label(config),
                "metric": metric,
                "gpal": spread(gpal.rows(surface, config)[metric]),
                "authors' scripts": spread(authors.rows(surface, config)[metric]),
            }
            for config in ranked(configs, order)
            for metric in metrics
        ]
        tables[surface] = pd.DataFrame(rows)
    return tables


def comparison_parts(surface: str, compared: dict[str, pd.DataFrame]) -> list[Part]:
    """A report's side-by-side section for ``surface`` (none if the scripts did not run
    it)."""
    if surface not in compared:
        return []
    return [
        Part("h2", f"gpal and the authors' scripts: {surface}"),
        Part("p", "Per policy and metric: median [interquartile range] (trials)."),
        Part("table", compared[surface]),
    ]


def speed_parts(speed: pd.DataFrame | None) -> list[Part]:
    """A report's section of CPU seconds per sample of both implementations."""
    if speed is None:
        return []
    return [
        Part("h2", "Speed: CPU seconds per sample"),
        Part(
            "p",
            "The trial loop's CPU time over its samples, median over the trials of each "
            "policy (trials in brackets), in the runs above (their machine and load).",
        ),
        Part("table", speed),
    ]
