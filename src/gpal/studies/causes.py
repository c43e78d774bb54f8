"""Why a claim is not reproduced: one measured cause from a fixed list.

A missed claim (verdict *partly* or *not*) gets the first of these causes that a figure
computed from our own results supports, tried in this order. Where the authors' own
scripts were run on the claim's configurations (:mod:`gpal.reference`), these come first
and say whose miss it is:

* ``reference``: the authors' scripts, run here under the same design, miss the claim as
  gpal does: the paper is not supported by its own code;
* ``definition`` (compared like with like): the scripts reproduce the claim only under
  one of their own definitions, and gpal's trials reproduce it under that same one;
* ``departure``: the scripts reproduce the claim, and so does gpal once the documented
  departures the claim depends on are switched to the scripts' side
  (:mod:`gpal.reference.choices`): a departure of gpal's, shown, not a defect;
* ``gpal differs``: the scripts reproduce the claim and gpal does not; the evidence then
  adds what the causes below found, and the difference is traced in docs/reference.md.

Without such a run (or past those):

* ``definition``: the claim recomputed under a published definition (the authors'
  scripts' RMSE, distance and convergence rule, docs/algorithm.md D3, D4, D10, in every
  combination) is reproduced;
* ``design``: the claim re-evaluated under a documented difference in data or design
  (e.g. the scripts' "noisy" runs that trained on the noiseless truth, D2) is reproduced;
* ``spread``: the paper's value lies inside the bootstrap 95 % interval of our statistic
  over our seeds (:func:`scipy.stats.bootstrap`, percentile method, seeded), so with the
  paper's trial counts the claim cannot be told apart from ours; never claimed when a
  sample of the statistic holds fewer than :data:`MIN_DISTINCT` distinct values;
* ``unexplained``: none of these; the evidence says what was checked.

Nothing here changes a verdict: the causes only explain the verdicts that the claim's
own check gave, and every alternative is computed from the same database.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.stats

DEFINITION, DESIGN, SPREAD, UNEXPLAINED = "definition", "design", "spread", "unexplained"
REFERENCE, DEPARTURE, GPAL_DIFFERS = "reference", "departure", "gpal differs"
#: The causes measured on gpal's results alone, in the order they are tried.
CAUSES = (DEFINITION, DESIGN, SPREAD, UNEXPLAINED)
#: The causes a run of the authors' scripts adds, tried before :data:`CAUSES`.
REFERENCE_CAUSES = (REFERENCE, DEPARTURE, GPAL_DIFFERS)
#: A bootstrap interval of a sample with fewer distinct values than this says nothing.
MIN_DISTINCT = 3
CONFIDENCE = 0.95
RESAMPLES = 9999
#: The bootstrap's random stream is fixed, so a report rebuilt from one database is the same.
BOOTSTRAP_SEED = 20240101


@dataclass(frozen=True)
class Statistic:
    """A claim's number as a function of per-configuration samples (one array of trial
    values each), and the interval [low, high] in which the paper's claim holds.

    ``function(*samples, axis=-1)`` must be vectorized along ``axis``, as
    :func:`scipy.stats.bootstrap` calls it on a batch of resamples at once.
    """

    what: str
    samples: tuple[np.ndarray, ...]
    function: Callable[..., np.ndarray]
    low: float
    high: float

    def value(self) -> float:
        return float(self.function(*self.samples, axis=-1))


@dataclass(frozen=True)
class Finding:
    """What one alternative evaluation of a claim gave: its label, our value under it,
    and whether the claim is then reproduced."""

    label: str
    ours: str
    reproduced: bool


@dataclass(frozen=True)
class Cause:
    """The cause of one missed claim and the computed figure behind it."""

    kind: str
    evidence: str


def bootstrap_interval(statistic: Statistic) -> tuple[float, float] | str:
    """The percentile bootstrap 95 % interval of ``statistic`` over its samples (each
    resampled on its own), or why it cannot be claimed."""
    thin = [s for s in statistic.samples if np.unique(s).size < MIN_DISTINCT]
    if thin:
        return (
            f"{len(thin)} of {len(statistic.samples)} samples hold fewer than "
            f"{MIN_DISTINCT} distinct values"
        )
    result = scipy.stats.bootstrap(
        statistic.samples,
        statistic.function,
        vectorized=True,
        paired=False,
        confidence_level=CONFIDENCE,
        n_resamples=RESAMPLES,
        method="percentile",
        rng=np.random.default_rng(BOOTSTRAP_SEED),
    )
    low, high = result.confidence_interval
    if not (np.isfinite(low) and np.isfinite(high)):
        return "the bootstrap interval is not finite"
    return float(low), float(high)


def interval_text(low: float, high: float) -> str:
    """[low, high] with open ends written as such."""
    left = "-inf" if low == -np.inf else f"{low:.3g}"
    right = "+inf" if high == np.inf else f"{high:.3g}"
    return f"[{left}, {right}]"


def spread_finding(statistic: Statistic | str) -> tuple[bool, str]:
    """Whether the paper's interval meets our bootstrap interval, and the figure (or, for
    a claim without a statistic, why it has none)."""
    if isinstance(statistic, str):
        return False, f"spread: not claimable, {statistic}"
    interval = bootstrap_interval(statistic)
    if isinstance(interval, str):
        return False, f"spread of {statistic.what}: not claimable, {interval}"
    low, high = interval
    meets = low <= statistic.high and high >= statistic.low
    n = "/".join(str(s.size) for s in statistic.samples)
    paper = interval_text(statistic.low, statistic.high)
    return meets, (
        f"{statistic.what} = {statistic.value():.3g}, bootstrap 95% interval "
        f"{interval_text(low, high)} over n={n} trials "
        f"{'meets' if meets else 'misses'} the paper's {paper}"
    )


def find_cause(
    definitions: Sequence[Finding],
    designs: Sequence[Finding],
    statistic: Statistic | str,
    checked: str = "",
) -> Cause:
    """The first cause the figures support (definition, design, spread), else
    ``unexplained`` with a list of what was checked; ``checked`` adds facts that rule
    other explanations out."""
    for finding in definitions:
        if finding.reproduced:
            return Cause(DEFINITION, f"under {finding.label}: {finding.ours}, reproduced")
    for finding in designs:
        if finding.reproduced:
            return Cause(DESIGN, f"{finding.label}: {finding.ours}, reproduced")
    meets, figure = spread_finding(statistic)
    if meets:
        return Cause(SPREAD, figure)
    notes = [f"{len(definitions)} published-definition recomputations, none reproduces"]
    if definitions:
        notes[0] += f" (under {definitions[-1].label}: {definitions[-1].ours})"
    if designs:
        notes.append(", ".join(f"{f.label}: {f.ours}" for f in designs) + " (not reproduced)")
    else:
        notes.append("no documented design difference applies")
    notes.append(figure)
    if checked:
        notes.append(checked)
    return Cause(UNEXPLAINED, "checked: " + "; ".join(notes))


# --- statistics the checks are made of ------------------------------------------------


def summary(values: np.ndarray, how: str, axis: int = -1) -> np.ndarray:
    """The median or the mean along ``axis`` (the report's checks use medians, the
    follow-up's tables means)."""
    return np.median(values, axis=axis) if how == "median" else np.mean(values, axis=axis)


def of_summaries(
    combine: Callable[[list[np.ndarray]], np.ndarray], how: str
) -> Callable[..., np.ndarray]:
    """A vectorized statistic: ``combine`` applied to each sample's median (or mean)."""

    def function(*samples: np.ndarray, axis: int = -1) -> np.ndarray:
        return combine([summary(s, how, axis) for s in samples])

    return function
