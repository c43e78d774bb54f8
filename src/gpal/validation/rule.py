"""The acceptance rule of a fast fit mode: paired differences judged against a margin.

A fast mode is a faithful stand-in for ``paper`` when, on the same seeds, its metrics
differ from paper's no more than paper's own spread allows and no more often than
chance. The design (docs/fit_modes.md gives the reasoning):

- Cells: every (surface, horizon, metric) of the validation design. The pairs of a cell
  are the seeds both modes ran; for the until-convergence metrics only the seeds where
  both modes converged. A cell with fewer than :data:`MIN_PAIRS` pairs has status
  "too few pairs" (the report's n/a) and is left out of every count.
- Margin d of a cell: max(0.5 x IQR of paper's values over the cell's pairs, floor),
  numpy's linear quantiles. Floors (:func:`floor`): 2 samples, 2 grid spacings of
  distance, 1 % of the surface's truth range for an RMSE; for the convergence rate d
  is 2 of 12 trials (differences are 0/±1 indicators, so their mean is a rate).
- Part 1, no systematic difference: per metric one stratified sign-flip test over its
  cells. The statistic is the sum over cells of (mean paired difference) / d; under
  the null every paired difference keeps or flips its sign independently, which
  flipping each element of the concatenated differences does exactly
  (``scipy.stats.permutation_test``, ``permutation_type='samples'``, 100 000 seeded
  draws, two-sided). Holm over the metrics; pass: no adjusted p below 0.05.
- Part 2, differences no larger than chance: a cell is flagged when the Hodges-Lehmann
  shift of its paired differences (for the rate: the mean difference, i.e. the
  difference of counts over the pairs) exceeds d in absolute value. q of a cell is the
  probability of a flag under its own sign flips (exact over all 2^n patterns). Pass:
  the number of flags is at most the 95th percentile of the sum of independent
  Bernoulli(q) (``scipy.stats.poisson_binom``), and no cell has |shift| > 2 d with an
  exact sign-flip p below 0.05 / (number of cells). That p tests the mean difference:
  the Hodges-Lehmann shift saturates under flips of equal-sized differences (twelve
  +10s give p = 0.146), the mean does not (p = 2 / 4096).

Parts 3 (same reproduction verdicts) and 4 (Townsend shadow fits) are judged in
:mod:`gpal.benchmarks.claims_agreement` and :mod:`gpal.validation.shadow`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from scipy import stats

from gpal.database.metrics import SurfaceFacts

#: Metrics of the rule, with the label the report prints.
METRICS: dict[str, str] = {
    "samples_to_converge": "samples until convergence",
    "distance_to_converge": "distance until convergence",
    "rmse_at_converge": "RMSE upon convergence",
    "final_rmse": "final RMSE",
    "converged": "convergence rate",
}
#: Metrics defined only for a converged trial: their pairs need both modes converged.
UNTIL_CONVERGENCE = ("samples_to_converge", "distance_to_converge", "rmse_at_converge")
#: Fewest pairs a cell needs to count.
MIN_PAIRS = 6
#: The rate's margin: 2 of 12 trials.
RATE_MARGIN = 2 / 12
SYSTEMATIC_DRAWS = 100_000
ALPHA = 0.05


def floor(metric: str, scale: SurfaceFacts) -> float:
    """The smallest margin of a metric: differences below it do not matter to a user."""
    if metric == "samples_to_converge":
        return 2.0
    if metric == "distance_to_converge":
        return 2.0 * scale.dx
    if metric in ("rmse_at_converge", "final_rmse"):
        return 0.01 * scale.truth_range
    raise ValueError(f"no floor for metric {metric!r}")


def margin(metric: str, paper: np.ndarray, scale: SurfaceFacts) -> float:
    """d of a cell: half paper's IQR over the cell's pairs, at least the metric's floor."""
    if metric == "converged":
        return RATE_MARGIN
    q1, q3 = np.quantile(paper, [0.25, 0.75])
    return float(max(0.5 * (q3 - q1), floor(metric, scale)))


def hodges_lehmann(diffs: np.ndarray, axis: int = -1) -> np.ndarray:
    """Median of the Walsh averages (d_i + d_j) / 2, i <= j, along ``axis``."""
    diffs = np.moveaxis(np.asarray(diffs, dtype=np.float64), axis, -1)
    i, j = np.triu_indices(diffs.shape[-1])
    return np.median((diffs[..., i] + diffs[..., j]) / 2.0, axis=-1)


def _mean(diffs: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(diffs, axis=axis)


def shift_statistic(metric: str) -> Callable[..., np.ndarray]:
    """The cell's shift: Hodges-Lehmann, or for the 0/1 rate the mean difference."""
    return _mean if metric == "converged" else hodges_lehmann


def exact_flip_distribution(diffs: np.ndarray, statistic: Callable[..., np.ndarray]):
    """The statistic under all 2^n sign patterns (scipy's exact one-sample null)."""
    return stats.permutation_test(
        (diffs,), statistic, permutation_type="samples", n_resamples=np.inf, vectorized=True
    )


@dataclass(frozen=True)
class Cell:
    """One (surface, horizon, metric) of the rule."""

    surface: str
    horizon: str
    metric: str
    pairs: int
    margin: float
    mean_difference: float
    shift: float  # fast - paper
    flagged: bool
    big: bool  # |shift| > 2 d and its sign-flip p below ALPHA / cells
    q: float  # P(flag) under the cell's own sign flips
    shift_p: float  # exact two-sided sign-flip p of the mean difference
    status: str  # counted | too few pairs
    diffs: tuple[float, ...] = ()  # fast - paper per pair, in seed order

    @property
    def counted(self) -> bool:
        return self.status == "counted"


def cell_pairs(group: pd.DataFrame, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """Paper and fast values of one (surface, horizon) by seed, over the cell's pairs."""
    wide = group.pivot(index="seed", columns="mode", values=metric).sort_index()
    if {"paper", "fast"} - set(wide.columns):
        return np.empty(0), np.empty(0)
    wide = wide[["paper", "fast"]]
    if metric in UNTIL_CONVERGENCE:
        wide = wide.dropna()
    return wide["paper"].to_numpy(np.float64), wide["fast"].to_numpy(np.float64)


def judge_cell(
    surface: str,
    horizon: str,
    metric: str,
    paper: np.ndarray,
    fast: np.ndarray,
    scale: SurfaceFacts,
) -> Cell:
    """Margin, shift, flag, q and shift p of one cell (the "big" test needs the cell
    count and is applied by :func:`judge_cells`)."""
    nan = float("nan")
    if len(paper) < MIN_PAIRS:
        return Cell(surface, horizon, metric, len(paper), nan, nan, nan, False, False, nan,
                    nan, "too few pairs", tuple(fast - paper))  # fmt: skip
    d = margin(metric, paper, scale)
    diffs = fast - paper
    statistic = shift_statistic(metric)
    shift = float(statistic(diffs))
    null = exact_flip_distribution(diffs, statistic)
    tolerance = 1e-12 * max(1.0, d)
    q = float(np.mean(np.abs(null.null_distribution) > d + tolerance))
    mean_test = null if statistic is _mean else exact_flip_distribution(diffs, _mean)
    return Cell(
        surface, horizon, metric, len(paper), d, float(diffs.mean()), shift,
        abs(shift) > d + tolerance, False, q, float(mean_test.pvalue), "counted", tuple(diffs),
    )  # fmt: skip


def judge_cells(metrics: pd.DataFrame, scales: Callable[[str], SurfaceFacts]) -> list[Cell]:
    """Every cell of the design (rows of ``metrics``: mode, surface, horizon, seed and the
    per-trial metrics), in a stable order, with the "big shift" test applied."""
    cells = []
    for (surface, horizon), group in metrics.groupby(["surface", "horizon"], sort=True):
        for metric in METRICS:
            paper, fast = cell_pairs(group, metric)
            cells.append(
                judge_cell(str(surface), str(horizon), metric, paper, fast, scales(surface))
            )
    counted = sum(c.counted for c in cells)
    limit = ALPHA / max(counted, 1)
    return [
        replace(c, big=c.counted and abs(c.shift) > 2 * c.margin and c.shift_p < limit)
        for c in cells
    ]


@dataclass(frozen=True)
class SystematicTest:
    """Part 1 for one metric."""

    metric: str
    cells: int
    statistic: float
    p: float
    p_holm: float


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm step-down adjusted p-values (scipy's false_discovery_control has no Holm)."""
    p = np.asarray(p_values, dtype=np.float64)
    adjusted = np.full(p.shape, np.nan)
    finite = np.flatnonzero(np.isfinite(p))
    order = finite[np.argsort(p[finite], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(order) - rank) * p[i]))
        adjusted[i] = running
    return adjusted.tolist()


def weighted_sum(weight: np.ndarray) -> Callable[..., np.ndarray]:
    """The statistic sum(weight * x) along ``axis`` (vectorized for permutation_test)."""

    def statistic(x: np.ndarray, axis: int = -1) -> np.ndarray:
        return np.sum(x * weight, axis=axis)

    return statistic


def systematic_tests(
    cells: Sequence[Cell], draws: int = SYSTEMATIC_DRAWS, seed: int = 0
) -> list[SystematicTest]:
    """Part 1: per metric, the stratified sign-flip test over its counted cells.

    The statistic is sum over cells of mean(diff) / d, i.e. sum(diff * 1 / (n_c d_c))
    over the concatenated differences, whose independent sign flips are the stratified
    null."""
    rows = []
    for metric in METRICS:
        chosen = [c for c in cells if c.metric == metric and c.counted]
        if not chosen:
            rows.append(SystematicTest(metric, 0, float("nan"), float("nan"), float("nan")))
            continue
        diffs = np.concatenate([np.asarray(c.diffs) for c in chosen])
        weight = np.concatenate([np.full(c.pairs, 1.0 / (c.pairs * c.margin)) for c in chosen])
        result = stats.permutation_test(
            (diffs,), weighted_sum(weight), permutation_type="samples", n_resamples=draws,
            vectorized=True, rng=np.random.default_rng(seed),
        )  # fmt: skip
        rows.append(
            SystematicTest(metric, len(chosen), float(result.statistic), float(result.pvalue), 0.0)
        )
    adjusted = holm([r.p for r in rows])
    return [replace(r, p_holm=a) for r, a in zip(rows, adjusted, strict=True)]


@dataclass(frozen=True)
class ChanceTest:
    """Part 2 over all counted cells."""

    cells: int
    flagged: int
    expected: float
    limit: int  # 95th percentile of the number of flags under chance
    big: int

    @property
    def passed(self) -> bool:
        return self.cells > 0 and self.flagged <= self.limit and self.big == 0


def chance_test(cells: Sequence[Cell]) -> ChanceTest:
    """Part 2: flags against their chance distribution, and no big significant shift."""
    counted = [c for c in cells if c.counted]
    q = np.array([c.q for c in counted])
    limit = int(stats.poisson_binom(q).ppf(0.95)) if len(q) else 0
    return ChanceTest(
        cells=len(counted),
        flagged=sum(c.flagged for c in counted),
        expected=float(q.sum()),
        limit=limit,
        big=sum(c.big for c in counted),
    )


def systematic_passed(tests: Sequence[SystematicTest]) -> bool:
    tested = [t for t in tests if np.isfinite(t.p_holm)]
    return bool(tested) and all(t.p_holm >= ALPHA for t in tested)


#: Claims whose verdicts must agree between the paper-mode and fast-mode grids.
MIN_AGREEING_CLAIMS = 24


def claims_agreement(paper: pd.DataFrame, fast: pd.DataFrame) -> pd.DataFrame:
    """Part 3: every claim of both reproduction reports with both verdicts and values.

    ``paper`` and ``fast`` are reproduction tables (``gpal report --csv``) of the same
    grid in the two fit modes; a claim present in only one of them disagrees.
    """
    keys = ["surface", "claim"]
    merged = paper[[*keys, "paper", "ours", "verdict"]].merge(
        fast[[*keys, "ours", "verdict"]],
        on=keys,
        how="outer",
        suffixes=("_paper_mode", "_fast_mode"),
    )
    merged = merged.rename(columns={"paper": "paper_value"})
    merged["agree"] = merged["verdict_paper_mode"] == merged["verdict_fast_mode"]
    return merged


@dataclass(frozen=True)
class Verdict:
    """The rule's four parts and the one verdict line."""

    systematic: bool
    chance: bool
    claims: bool | None  # None: the part's inputs were not given
    shadow: bool | None

    @property
    def passed(self) -> bool:
        return all(
            part is True for part in (self.systematic, self.chance, self.claims, self.shadow)
        )

    def line(self) -> str:
        def word(part: bool | None) -> str:
            return "not run" if part is None else ("pass" if part else "FAIL")

        parts = (
            f"1 systematic {word(self.systematic)}, 2 chance {word(self.chance)}, "
            f"3 claims {word(self.claims)}, 4 Townsend shadow {word(self.shadow)}"
        )
        if self.passed:
            return f"VERDICT: fast may become the default ({parts})"
        return f"VERDICT: fast may NOT become the default ({parts})"
