"""The follow-up study's stated findings as data: its policies, the wording of each
finding with the rule that tests it on our trials, and the readings of "similar".

The follow-up (Akemoto et al., "Cost-Aware Query Policies in Active Learning for
Efficient Autonomous Robotic Exploration", arXiv 2411.00137) compares three query
policies, which are strategies here (docs/algorithm.md "Strategies"):

* distance-constrained variance at a horizon of h dx: ``gpal_jump`` at horizon h;
* conventional (unconstrained) variance: ``gpal_jump`` at horizon ``global``;
* distance-normalized variance: ``gpal_norm``.

Each finding is a claim checked with the rules of :mod:`gpal.studies.verdicts` on the means of
its per-trial metrics (the view ``followup_metrics``, ``sql/followup.sql``). Only the
findings' wording and the readings of "similar" are typed; every number is computed
from the database (:mod:`gpal.studies.followup.report`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from gpal.strategies import declared_configs
from gpal.studies.causes import Statistic
from gpal.studies.verdicts import (
    ABSENT,
    Check,
    Claim,
    Config,
    Design,
    NoStatistic,
    Outcome,
    Results,
    share_verdict,
)

CONSTRAINED: tuple[Config, ...] = tuple(
    c for c in declared_configs("gpal_jump") if c[1] != "global"
)
CONVENTIONAL: Config = ("gpal_jump", "global")
NORMALIZED: Config = ("gpal_norm", "global")
POLICIES: tuple[Config, ...] = (*CONSTRAINED, CONVENTIONAL, NORMALIZED)
#: The policies that consider distance (the follow-up's "cost-aware" ones).
COST_AWARE: tuple[Config, ...] = (*CONSTRAINED, NORMALIZED)
#: The per-trial metrics of the follow-up, in its tables' order (sql/followup.sql).
METRICS = ("e_c", "e_n", "i_c", "d_c", "d_c_sq", "e_dc", "e_dc_sq", "e_ic")
#: "Similar" / "comparable" is read as a mean within 75-125 % of the conventional's,
#: as the seed report reads "similar".
SIMILAR = 0.25
#: "At least a magnitude less": at most a tenth.
MAGNITUDE = 0.1


def label(config: Config) -> str:
    """The follow-up's name of a configuration: 'distance-constrained 2 dx'."""
    if config == CONVENTIONAL:
        return "conventional"
    if config == NORMALIZED:
        return "distance-normalized"
    strategy, horizon = config
    return f"distance-constrained {horizon} dx" if strategy == "gpal_jump" else plain(config)


def plain(config: Config) -> str:
    return f"{config[0]} {config[1]}"


def short(config: Config) -> str:
    """A compact name for tables: '2 dx', 'conventional', 'normalized'."""
    if config in CONSTRAINED:
        return f"{config[1]} dx"
    return {CONVENTIONAL: "conventional", NORMALIZED: "normalized"}.get(config, plain(config))


# --- findings ------------------------------------------------------------------------


Sample = tuple[str, Config, str]  # (surface, configuration, metric): one trial sample


@dataclass(frozen=True)
class Term:
    """One condition of a finding: ``function`` of the means of the ``samples`` it names
    must be <= the finding's bound. ``note`` says what it is."""

    note: str
    samples: tuple[Sample, ...]
    function: Callable[[list[np.ndarray]], np.ndarray]


Terms = Callable[[Results], list[Term]]


def every_term(terms_of: Terms, bound: float, what: str, strict: bool = False) -> Check:
    """A finding that holds if every term's value is <= ``bound`` (< with ``strict``, for
    "lower than" and "highest", where a tie does not count): verdict by the share of terms
    that hold; statistic the largest term value, with the paper's interval (-inf, bound].
    A sample several terms name (the conventional's, say) is resampled once."""

    def check(r: Results) -> Outcome:
        terms = terms_of(r)
        if not terms:
            return ABSENT
        values = [float(t.function([np.mean(r.values(*k)) for k in t.samples])) for t in terms]
        hits = [v < bound if strict else v <= bound for v in values]
        ours = "; ".join(t.note.format(value=v) for t, v in zip(terms, values, strict=True))
        relation = "<" if strict else "<="
        reason = f"{sum(hits)} of {len(hits)} conditions hold ({what} {relation} {bound:g})"
        return Outcome(ours, share_verdict(hits), reason)

    def statistic(r: Results) -> Statistic | NoStatistic:
        terms = terms_of(r)
        if not terms:
            return "none of the configurations it compares was run"
        keys = list(dict.fromkeys(k for t in terms for k in t.samples))
        where = {k: n for n, k in enumerate(keys)}

        def largest(*samples: np.ndarray, axis: int = -1) -> np.ndarray:
            means = [np.mean(s, axis=axis) for s in samples]
            values = [t.function([means[where[k]] for k in t.samples]) for t in terms]
            return np.max(np.stack(values), axis=0)

        samples = tuple(r.values(*k) for k in keys)
        return Statistic(f"largest {what}", samples, largest, -np.inf, bound)

    return Check(check, statistic)


def _surfaces(r: Results) -> list[str]:
    return sorted(r.trials.surface.unique())


def _present(r: Results, surface: str, configs: Sequence[Config], metric: str) -> list[Config]:
    return [c for c in r.present(surface, configs) if r.values(surface, c, metric).size]


def minus_best_other(summaries: list[np.ndarray]) -> np.ndarray:
    """The first mean minus the lowest of the others (<= 0: the first is the lowest)."""
    return summaries[0] - np.min(np.stack(summaries[1:]), axis=0)


def best_other_minus(summaries: list[np.ndarray]) -> np.ndarray:
    """The highest of the others minus the first mean (<= 0: the first is the highest)."""
    return np.max(np.stack(summaries[1:]), axis=0) - summaries[0]


def extreme(target: Config, metric: str, lowest: bool) -> Check:
    """``target`` has the lowest (or highest) mean ``metric`` of all policies, on every
    surface."""

    def terms(r: Results) -> list[Term]:
        out = []
        for surface in _surfaces(r):
            present = _present(r, surface, POLICIES, metric)
            if target not in present or len(present) < 2:
                continue
            others = [c for c in present if c != target]
            means = {c: r.mean(surface, c, metric) for c in present}
            pick = min if lowest else max
            winner = pick(means, key=means.__getitem__)
            note = (
                f"{surface}: {'lowest' if lowest else 'highest'} {short(winner)} "
                f"({means[winner]:.3g}), {short(target)} {means[target]:.3g}"
            )
            samples = tuple((surface, c, metric) for c in (target, *others))
            function = minus_best_other if lowest else best_other_minus
            out.append(Term(note, samples, function))
        return out

    word = "lowest" if lowest else "highest"
    what = f"gap of {short(target)} to the {word} other mean {metric}"
    return every_term(terms, 0.0, what, strict=True)


def ratio_to_conventional(
    policies: Sequence[Config], metric: str, bound: float, two_sided: bool
) -> Check:
    """For each policy and surface, its mean ``metric`` over the conventional's: within
    1 +- ``bound`` (``two_sided``), or at most ``bound``."""

    def ratio(summaries: list[np.ndarray]) -> np.ndarray:
        value = summaries[0] / summaries[1]
        return np.abs(value - 1) if two_sided else value

    def terms(r: Results) -> list[Term]:
        out = []
        for surface in _surfaces(r):
            if not r.values(surface, CONVENTIONAL, metric).size:
                continue
            for policy in _present(r, surface, policies, metric):
                name = "abs(ratio - 1)" if two_sided else "ratio"
                note = f"{surface} {short(policy)} {name} {{value:.3g}}"
                samples = ((surface, policy, metric), (surface, CONVENTIONAL, metric))
                out.append(Term(note, samples, ratio))
        return out

    ratio_text = f"mean {metric} / conventional's"
    return every_term(terms, bound, f"abs({ratio_text} - 1)" if two_sided else ratio_text)


def below_normalized(metrics: Sequence[str]) -> Check:
    """Every distance-constrained horizon has a lower mean of each of ``metrics`` than
    the distance-normalized policy, on every surface."""

    def terms(r: Results) -> list[Term]:
        out = []
        for surface in _surfaces(r):
            for metric in metrics:
                if not r.values(surface, NORMALIZED, metric).size:
                    continue
                for policy in _present(r, surface, CONSTRAINED, metric):
                    samples = ((surface, policy, metric), (surface, NORMALIZED, metric))
                    note = f"{surface} {metric} {short(policy)} - normalized {{value:.3g}}"
                    out.append(Term(note, samples, difference))
        return out

    what = "mean of a constrained horizon minus the normalized one's"
    return every_term(terms, 0.0, what, strict=True)


def difference(summaries: list[np.ndarray]) -> np.ndarray:
    return summaries[0] - summaries[1]


#: The horizon of ours that reaches as far as the scripts' "k dx" disk: radius sqrt(k) dx,
#: 7 and 10 both sqrt(7) dx (docs/algorithm.md D15): 1, 2 and 3 dx reach the
#: 8-neighbourhood (our 1), 5, 7 and 10 dx about two cells (our 2).
SCRIPT_REACH = {"1": "1", "2": "1", "3": "1", "5": "2", "7": "2", "10": "2"}


def reach_design(target: Config, metric: str, lowest: bool) -> tuple[Design, ...]:
    """The D15 re-check of a best/worst finding: the horizon that reaches as far as the
    scripts' disk of the claimed label."""
    if target not in CONSTRAINED:
        return ()
    reached = ("gpal_jump", SCRIPT_REACH[target[1]])
    text = (
        f"D15 (the scripts' {target[1]} dx disk, radius sqrt({target[1]}) dx capped at "
        f"sqrt(7), reaches as far as our {reached[1]} dx)"
    )
    return (Design(text, check=extreme(reached, metric, lowest)),)


def finding(text: str, paper: str, target: Config, metric: str, lowest: bool) -> Claim:
    """A 'best' or 'worst' finding, with its D15 re-check."""
    return Claim(
        "all", text, paper, extreme(target, metric, lowest), reach_design(target, metric, lowest)
    )


FINDINGS: tuple[Claim, ...] = (
    Claim("all", "considering distance ... similar RMS error to conventional methods",
          "similar (read as 75-125 %)", ratio_to_conventional(COST_AWARE, "e_c", SIMILAR, True)),
    Claim("all", "... but with at least a magnitude less distance traveled", "<= 10 %",
          ratio_to_conventional(COST_AWARE, "d_c", MAGNITUDE, False)),
    Claim("all", "distance-constrained variance performed better than distance-normalized",
          "lower e_dc and e_ic at every horizon", below_normalized(("e_dc", "e_ic"))),
    finding("best e_dc: 2 dx", "2 dx lowest", ("gpal_jump", "2"), "e_dc", True),
    finding("best e_ic: 10 dx", "10 dx lowest", ("gpal_jump", "10"), "e_ic", True),
    finding("best i_c: 7 dx", "7 dx lowest", ("gpal_jump", "7"), "i_c", True),
    finding("best d_c: 2 dx", "2 dx lowest", ("gpal_jump", "2"), "d_c", True),
    finding("worst e_c: 1 dx", "1 dx highest", ("gpal_jump", "1"), "e_c", False),
    finding("worst i_c: 1 dx", "1 dx highest", ("gpal_jump", "1"), "i_c", False),
    finding("worst d_c: conventional", "conventional highest", CONVENTIONAL, "d_c", False),
    Claim("all", "apart from the 1 dx horizon, [the cost-aware policies] converge to an NRMSE "
          "comparable with the conventional AL method", "comparable (read as 75-125 %)",
          ratio_to_conventional(tuple(c for c in COST_AWARE if c != ("gpal_jump", "1")), "e_n",
                                SIMILAR, True)),
)  # fmt: skip

#: The follow-up's definitions that differ from ours: the scripts' squared step (D4).
SQUARED_STEP: tuple[tuple[str, dict[str, str]], ...] = (
    ("D4 (distance as summed squared steps)", {"d_c": "d_c_sq", "e_dc": "e_dc_sq"}),
)
