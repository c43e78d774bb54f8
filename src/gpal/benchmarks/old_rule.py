"""The withdrawn IQR rule, kept as information: each mode's median against the IQR of the
other half of its own seeds.

The rule compared the fast mode's median with the paper mode's interquartile range; the
self-check below applies it to each mode against itself, where every "outside" is a false
alarm. It rejected paper mode against itself in 25 of 60 comparisons, so it cannot tell
fast from paper at this seed count and no longer enters the verdict
(:mod:`gpal.benchmarks.fit_rule` is the rule).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from gpal.benchmarks.fit_rule import METRICS
from gpal.benchmarks.fit_traces import MODES
from gpal.pages import markdown_table


@dataclass(frozen=True)
class RuleOutcome:
    """The acceptance rule on one metric: candidate median against the reference IQR."""

    reference_n: int
    candidate_n: int
    q1: float
    median: float
    q3: float
    candidate_median: float
    status: str  # inside | outside | fast has no value | n/a


def iqr_rule(reference: np.ndarray, candidate: np.ndarray) -> RuleOutcome:
    """Is the candidate's median inside the reference's [Q1, Q3]? NaN values are dropped.

    Fewer than two reference values: "n/a" (does not count); no candidate value where
    the reference has some: a failure ("fast has no value")."""
    nan = float("nan")
    reference = reference[np.isfinite(reference)]
    candidate = candidate[np.isfinite(candidate)]
    q1, med, q3 = np.quantile(reference, [0.25, 0.5, 0.75]) if reference.size else (nan,) * 3
    candidate_median = float(np.median(candidate)) if candidate.size else nan
    if reference.size < 2:
        status = "n/a"
    elif not candidate.size:
        status = "fast has no value"
    else:
        status = "inside" if q1 <= candidate_median <= q3 else "outside"
    return RuleOutcome(
        int(reference.size), int(candidate.size), float(q1), float(med), float(q3),
        candidate_median, status,
    )  # fmt: skip


#: Seeds per half the self-check needs: with fewer, an IQR says little.
MIN_HALF = 3


#: False alarms named in the self-check table (all are in its CSV).
SHOWN = 4


def self_check(metrics: pd.DataFrame) -> pd.DataFrame:
    """The acceptance rule applied to each mode against itself.

    For every (mode, surface, horizon, metric): the median over the first half of the
    seeds (sorted; with an odd count the last seed is left out) against the IQR of the
    second half, over the paired trials the verdict uses: the design of the verdict with
    the same method on both sides. Every "outside" is therefore a false alarm, and their
    share calibrates the verdict: a rule that rejects a mode against itself at this seed
    count cannot tell fast from paper. Groups with fewer than :data:`MIN_HALF` seeds per
    half are left out. This does not enter the verdict.
    """
    rows = []
    for (mode, surface, horizon), group in metrics.groupby(["mode", "surface", "horizon"]):
        seeds = np.sort(group["seed"].unique())
        half = len(seeds) // 2
        if half < MIN_HALF:
            continue
        first = group[group["seed"].isin(seeds[:half])]
        second = group[group["seed"].isin(seeds[half : 2 * half])]
        for metric in METRICS:
            outcome = iqr_rule(second[metric].to_numpy(), first[metric].to_numpy())
            rows.append(
                {
                    "mode": mode,
                    "surface": surface,
                    "horizon": horizon,
                    "metric": metric,
                    "candidate_seeds": f"{seeds[0]}-{seeds[half - 1]}",
                    "reference_seeds": f"{seeds[half]}-{seeds[2 * half - 1]}",
                    **outcome.__dict__,
                }
            )
    columns = ["mode", "surface", "horizon", "metric", "candidate_seeds", "reference_seeds"]
    return pd.DataFrame(rows, columns=[*columns, *RuleOutcome.__dataclass_fields__])


def self_check_lines(check: pd.DataFrame) -> list[str]:
    """The self-check section of the report: false alarms per mode, and which."""
    if check.empty:
        return ["", f"Self-check of the rule: needs at least {2 * MIN_HALF} seeds per mode."]
    rows = []
    for mode in [m for m in MODES if m in set(check["mode"])]:
        group = check[check["mode"] == mode]
        counted = group[group["status"] != "n/a"]
        failed = counted[counted["status"] != "inside"]
        names = [f"{r.surface}/h={r.horizon}/{r.metric}" for r in failed.itertuples()]
        which = ", ".join(names[:SHOWN]) + (
            f" and {len(names) - SHOWN} more" * (len(names) > SHOWN)
        )
        rows.append(
            (
                mode,
                group["candidate_seeds"].iloc[0],
                group["reference_seeds"].iloc[0],
                len(counted),
                len(failed),
                which or "—",
            )
        )
    columns = [
        "mode",
        "candidate seeds",
        "reference seeds",
        "comparisons",
        "outside",
        f"which (first {SHOWN}; all in fast_vs_paper_self_check.csv)",
    ]
    return [
        "",
        "Self-check of the rule (each mode against itself: median of the first half of the",
        "seeds against the IQR of the second half; the same method on both sides, so every",
        "'outside' is a false alarm of the rule at this seed count):",
        "",
        *markdown_table(pd.DataFrame(rows, columns=columns), compact=True).splitlines(),
    ]
