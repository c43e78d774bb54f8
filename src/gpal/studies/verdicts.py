"""Checking a paper's claims against per-trial results: verdict rules and check builders.

A claim is checked by a :class:`Check`: its outcome on a :class:`Results` (our value, a
verdict, a reason) and, where the claim is a number, the :class:`gpal.studies.causes.Statistic`
a bootstrap interval is taken of. Verdict rules, the same for every claim:

* a quoted range: *reproduced* if our median lies inside it, *partly* if our
  min-max range overlaps it, *not* otherwise (also *not* if no trial converged);
* a rate ("all", "100 %", "never"): *reproduced* if it holds for every named
  configuration, *partly* if for at least half of them, *not* otherwise;
* a comparison ("less than every other"): on medians, *reproduced* if it holds
  against every competitor, *partly* if against at least half, *not* otherwise.

A :class:`Results` can be re-read under other definitions (:meth:`Results.redefined`)
or with one surface's trials standing in for another's (:meth:`Results.with_twin`), so
the same check measures what a published definition or design would have given.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from gpal.studies.causes import (
    DEFINITION,
    DEPARTURE,
    GPAL_DIFFERS,
    REFERENCE,
    Cause,
    Finding,
    Statistic,
    find_cause,
    of_summaries,
)

REPRODUCED, PARTLY, NOT, NOT_RUN = "reproduced", "partly", "not", "not run"
Config = tuple[str, str]  # (strategy, horizon)


def plain_label(config: Config) -> str:
    """'gpal_jump 2 dx': a configuration named by its strategy and horizon."""
    strategy, horizon = config
    return f"{strategy} {horizon}" if horizon == "global" else f"{strategy} {horizon} dx"


@dataclass(frozen=True)
class Outcome:
    ours: str
    verdict: str
    reason: str


ABSENT = Outcome("not run", NOT_RUN, "the configuration is not in this run's config")


class Results:
    """Per-trial values of one database (one row per trial) and how a study names its
    configurations (``label``)."""

    def __init__(self, trials: pd.DataFrame, label: Callable[[Config], str] = plain_label) -> None:
        self.trials = trials
        self.label = label

    def has(self, surface: str) -> bool:
        return bool((self.trials.surface == surface).any())

    def rows(self, surface: str, config: Config) -> pd.DataFrame:
        t = self.trials
        return t[(t.surface == surface) & (t.strategy == config[0]) & (t.horizon == config[1])]

    def present(self, surface: str, configs: Iterable[Config]) -> list[Config]:
        return [c for c in configs if len(self.rows(surface, c))]

    def values(self, surface: str, config: Config, column: str) -> np.ndarray:
        """Non-null values of ``column`` (convergence metrics exist only if converged)."""
        return self.rows(surface, config)[column].dropna().to_numpy(dtype=float)

    def median(self, surface: str, config: Config, column: str) -> float:
        v = self.values(surface, config, column)
        return float(np.median(v)) if v.size else float("nan")

    def mean(self, surface: str, config: Config, column: str) -> float:
        v = self.values(surface, config, column)
        return float(np.mean(v)) if v.size else float("nan")

    def rate(self, surface: str, config: Config, column: str = "converged") -> float:
        rows = self.rows(surface, config)
        return float(rows[column].astype(bool).mean()) if len(rows) else float("nan")

    def redefined(self, columns: Mapping[str, str]) -> Results:
        """The same trials with each column ``ours`` read from column ``columns[ours]``:
        our metrics under another definition."""
        trials = self.trials.copy()
        for ours, other in columns.items():
            trials[ours] = self.trials[other]
        return Results(trials, self.label)

    def restricted_to(self, other: Results) -> Results:
        """The trials of the (surface, strategy, horizon) configurations ``other`` has."""
        keys = ["surface", "strategy", "horizon"]
        present = other.trials[keys].astype(str).drop_duplicates()
        mine = self.trials[keys].astype(str)
        kept = mine.merge(present, on=keys, how="left", indicator=True)["_merge"] == "both"
        return Results(self.trials[kept.to_numpy()].reset_index(drop=True), self.label)

    def with_twin(self, surface: str, twin: str) -> Results:
        """The trials of ``twin`` standing in for those of ``surface`` (twin's own stay)."""
        t = self.trials
        stand_in = t[t.surface == twin].assign(surface=surface)
        trials = pd.concat([t[t.surface != surface], stand_in], ignore_index=True)
        return Results(trials, self.label)


#: What a statistic function returns when there is no number to take an interval of.
NoStatistic = str


def no_statistic(results: Results) -> Statistic | NoStatistic:
    """For claims that are rates of yes/no outcomes: no interval to take."""
    return "the claim is a rate of yes/no outcomes (fewer than 3 distinct values)"


@dataclass(frozen=True)
class Check:
    """How one claim is checked: its outcome on a set of results, and the statistic a
    bootstrap interval is taken of (where the claim is not a number, or no trial has a
    value, a line saying so)."""

    outcome: Callable[[Results], Outcome]
    statistic: Callable[[Results], Statistic | NoStatistic] = no_statistic

    def __call__(self, results: Results) -> Outcome:
        return self.outcome(results)


def describe(values: np.ndarray, scale: float = 1.0, unit: str = "") -> str:
    """'median m (min-max, n)' of ``values * scale``."""
    if values.size == 0:
        return "none converged"
    v = values * scale
    return f"{np.median(v):.3g}{unit} ({v.min():.3g}-{v.max():.3g}{unit}, n={v.size})"


def range_verdict(values: np.ndarray, lo: float, hi: float) -> str:
    if values.size == 0:
        return NOT
    if lo <= np.median(values) <= hi:
        return REPRODUCED
    return PARTLY if values.max() >= lo and values.min() <= hi else NOT


def share_verdict(hits: Sequence[bool]) -> str:
    if not hits:
        return NOT
    share = sum(hits) / len(hits)
    return REPRODUCED if share == 1 else PARTLY if share >= 0.5 else NOT


def in_range(
    surface: str,
    config: Config,
    column: str,
    lo: float,
    hi: float,
    scale: float = 1.0,
    compat: str | None = None,
    unit: str = "",
) -> Check:
    """Our values of ``column`` for one configuration against the paper's [lo, hi]."""

    def check(r: Results) -> Outcome:
        if not len(r.rows(surface, config)):
            return ABSENT
        values = r.values(surface, config, column)
        verdict = range_verdict(values * scale, lo, hi)
        n = len(r.rows(surface, config))
        reason = f"{100 * r.rate(surface, config):.0f}% of {n} trials converged"
        if compat:
            alt = r.values(surface, config, compat)
            alt_verdict = range_verdict(alt * scale, lo, hi)
            reason += (
                f"; scripts' definitions: {describe(alt, scale, unit)}, which would be "
                f"'{alt_verdict}'"
            )
        return Outcome(describe(values, scale, unit), verdict, reason)

    def statistic(r: Results) -> Statistic | NoStatistic:
        values = r.values(surface, config, column) * scale
        if not values.size:
            return f"no trial of {r.label(config)} has a {column} (none converged)"
        what = f"median {column} of {r.label(config)}" + (f" (x{scale:g})" if scale != 1 else "")
        return Statistic(what, (values,), of_summaries(first, "median"), lo, hi)

    return Check(check, statistic)


def first(summaries: list[np.ndarray]) -> np.ndarray:
    return summaries[0]


def rates(surface: str, configs: Sequence[Config], want: float, column: str = "converged") -> Check:
    """Every configuration's rate of ``column`` equals ``want`` (1 = always, 0 = never)."""

    def check(r: Results) -> Outcome:
        present = r.present(surface, configs)
        if not present:
            return ABSENT
        got = {c: r.rate(surface, c, column) for c in present}
        ours = ", ".join(f"{r.label(c)} {100 * v:.0f}%" for c, v in got.items())
        compat = ", ".join(
            f"{r.label(c)} {100 * r.rate(surface, c, 'compat_converged'):.0f}%" for c in present
        )
        reason = f"scripts' convergence rule: {compat}" if column == "converged" else ""
        return Outcome(ours, share_verdict([abs(v - want) < 1e-9 for v in got.values()]), reason)

    return Check(check)


def only(
    surface: str,
    winners: Sequence[Config],
    population: Sequence[Config],
    column: str = "converged",
    full: bool = True,
) -> Check:
    """Only ``winners`` among ``population`` have the property: with ``full``, winners
    always (rate 1) and the others not always (rate < 1); without, winners sometimes and
    the others never."""

    def check(r: Results) -> Outcome:
        everyone = r.present(surface, population)
        got = {c: r.rate(surface, c, column) for c in everyone}
        hits = [
            (got[c] == 1.0 if full else got[c] > 0)
            if c in winners
            else (got[c] < 1.0 if full else got[c] == 0)
            for c in everyone
        ]
        ours = ", ".join(f"{r.label(c)} {100 * v:.0f}%" for c, v in got.items())
        return Outcome(
            ours, share_verdict(hits), f"{sum(hits)} of {len(hits)} configurations as claimed"
        )

    return Check(check)


def _rival_samples(
    r: Results, surface: str, target: Config, rivals: Sequence[Config], column: str
) -> list[np.ndarray]:
    """The non-empty samples of ``column`` of every present rival but the target."""
    samples = [r.values(surface, c, column) for c in r.present(surface, rivals) if c != target]
    return [s for s in samples if s.size]


#: Two medians this close (relative) are one value: the same path summed in another
#: order differs in its last bits (the scripts' NN and local policies are one policy, D7,
#: and their medians differ by 2e-16), and rounding must not rank them.
TIE_RTOL = 1e-9


def below(value: float, other: float) -> bool:
    """``value`` is lower than ``other`` by more than rounding (:data:`TIE_RTOL`)."""
    return value < other and not np.isclose(value, other, rtol=TIE_RTOL, atol=0.0)


def lowest(
    surface: str, target: Config, column: str, rivals: Sequence[Config], compat: str | None = None
) -> Check:
    """The target's median ``column`` is below each rival's (rivals without a value are
    skipped: a configuration that never converged has no convergence metric)."""

    def check(r: Results) -> Outcome:
        if not len(r.rows(surface, target)):
            return ABSENT
        mine = r.median(surface, target, column)
        others = {
            c: r.median(surface, c, column) for c in r.present(surface, rivals) if c != target
        }
        others = {c: v for c, v in others.items() if np.isfinite(v)}
        if not np.isfinite(mine):
            return Outcome(f"{r.label(target)}: none converged", NOT, "no value to compare")
        hits = [below(mine, v) for v in others.values()]
        beaten_by = [r.label(c) for c, v in others.items() if not below(mine, v)]
        ours = f"{r.label(target)} median {mine:.3g}; best rival " + (
            f"{min(others.values()):.3g}" if others else "none"
        )
        reason = (
            "lower than every rival" if not beaten_by else f"not lower than {', '.join(beaten_by)}"
        )
        if compat:
            alt = r.median(surface, target, compat)
            alt_others = [r.median(surface, c, compat) for c in others]
            wins = sum(below(alt, v) for v in alt_others if np.isfinite(v))
            reason += f"; scripts' definitions: lower than {wins} of {len(alt_others)}"
        return Outcome(ours, share_verdict(hits), reason)

    def statistic(r: Results) -> Statistic | NoStatistic:
        mine = r.values(surface, target, column)
        others = _rival_samples(r, surface, target, rivals, column)
        if not mine.size or not others:
            return f"no {column} of {r.label(target)} or of any rival to compare"
        what = f"median {column} of {r.label(target)} minus the lowest rival median"
        return Statistic(what, (mine, *others), of_summaries(below_all, "median"), -np.inf, 0.0)

    return Check(check, statistic)


def below_all(summaries: list[np.ndarray]) -> np.ndarray:
    """The first summary minus the smallest of the others (< 0: it is below all)."""
    return summaries[0] - np.min(np.stack(summaries[1:]), axis=0)


def ratio_range(
    surface: str,
    target: Config,
    rivals: Sequence[Config],
    column: str,
    lo: float,
    hi: float,
    minus_one: bool = False,
) -> Check:
    """Ratios of the target's median ``column`` to each converged rival's median, in %."""
    offset = 1 if minus_one else 0

    def check(r: Results) -> Outcome:
        if not len(r.rows(surface, target)):
            return ABSENT
        mine = r.median(surface, target, column)
        ratios = []
        for rival in r.present(surface, rivals):
            theirs = r.median(surface, rival, column)
            if np.isfinite(theirs) and theirs > 0 and np.isfinite(mine):
                ratios.append(100 * (mine / theirs - offset))
        values = np.asarray(ratios)
        return Outcome(
            describe(values, unit="%"),
            range_verdict(values, lo, hi),
            f"{values.size} converged rival configuration(s)",
        )

    def statistic(r: Results) -> Statistic | NoStatistic:
        mine = r.values(surface, target, column)
        others = [s for s in _rival_samples(r, surface, target, rivals, column) if np.median(s) > 0]
        if not mine.size or not others:
            return f"no {column} of {r.label(target)} or of a converged rival to compare"

        def median_ratio(summaries: list[np.ndarray]) -> np.ndarray:
            ratios = [100 * (summaries[0] / theirs - offset) for theirs in summaries[1:]]
            return np.median(np.stack(ratios), axis=0)

        what = f"median over rivals of 100 x ({column} of {r.label(target)} / rival's" + (
            " - 1)" if minus_one else ")"
        )
        return Statistic(what, (mine, *others), of_summaries(median_ratio, "median"), lo, hi)

    return Check(check, statistic)


@dataclass(frozen=True)
class Design:
    """A documented difference in data or design, as a way to re-check a claim: with
    another check (``check``, e.g. the horizon the scripts' radius reaches) and/or on
    results changed the way the difference changes them (``transform``)."""

    label: str
    check: Check | None = None
    transform: Callable[[Results], Results] | None = None


@dataclass(frozen=True)
class Choice:
    """The authors' scripts' choices on a claim gpal alone misses: the documented
    departures it switches to the scripts' side (``label``) and the trials the claim is
    re-checked on, ``trials(gpal, choices)`` from gpal's study and gpal's run with those
    choices (None when a trial it needs is not there)."""

    label: str
    trials: Callable[[Results, Results], Results | None]


@dataclass(frozen=True)
class Claim:
    """One checkable statement of a paper, how to check it, the documented design
    differences that may explain a miss, and the scripts' choices it is re-checked with
    where only the scripts reproduce it."""

    surface: str
    text: str  # the paper's wording
    paper: str  # the paper's value or range, as quoted
    check: Check
    designs: tuple[Design, ...] = ()
    choice: Choice | None = None


Definitions = Sequence[tuple[str, Mapping[str, str]]]


def explain(
    claim: Claim,
    results: Results,
    definitions: Definitions,
    designs: Sequence[Design] = (),
    checked: str = "",
) -> Cause:
    """The cause of a missed claim (:func:`gpal.studies.causes.find_cause`): the claim's own
    check re-run under each published definition (``definitions``: label -> our column
    -> the column under that definition) and each design difference (the claim's own
    and ``designs``), then the bootstrap interval of its statistic."""

    def finding(label: str, check: Check, on: Results) -> Finding:
        outcome = check(on)
        return Finding(label, outcome.ours, outcome.verdict == REPRODUCED)

    redefined = [finding(label, claim.check, results.redefined(c)) for label, c in definitions]
    alternatives = [
        finding(
            design.label,
            design.check or claim.check,
            design.transform(results) if design.transform else results,
        )
        for design in (*claim.designs, *designs)
    ]
    return find_cause(redefined, alternatives, claim.check.statistic(results), checked)


#: The authors' cell of a claim whose outcome on gpal's trials changes without the
#: configurations the scripts were not run on: their trials cannot check it.
NEEDS_OTHERS = Outcome(
    "not run", NOT_RUN, "the claim compares configurations the scripts were not run on"
)


@dataclass(frozen=True)
class AuthorsOutcome:
    """The claim's check on the authors' trials (``outcome``) and, where it holds there
    only under one of the scripts' own definitions (``definition``, its label), the
    check on gpal's trials under that same definition (``gpal_alike``): whose miss a
    claim is then compares the two implementations like with like."""

    outcome: Outcome
    definition: str = ""
    gpal_alike: Outcome | None = None
    #: The check on gpal's trials with the scripts' choices (:mod:`gpal.reference.choices`):
    #: the departures switched, and the outcome.
    choice: tuple[str, Outcome] | None = None


def authors_outcome(
    claim: Claim, authors: Results, gpal: Results, definitions: Definitions
) -> AuthorsOutcome:
    """The claim's check on the authors' trials, under our definitions and, where that
    misses, under each of the scripts' own (``definitions``): a miss of the scripts is
    only called one when no definition reproduces the claim on their trials. A claim
    whose outcome on gpal's trials depends on configurations the scripts did not run
    (a comparison with the science-blind paths, a conclusion over surfaces they have no
    twin of) is not checked on theirs (:data:`NEEDS_OTHERS`)."""
    if claim.check(gpal.restricted_to(authors)) != claim.check(gpal):
        return AuthorsOutcome(NEEDS_OTHERS)
    first = claim.check(authors)
    if first.verdict in (REPRODUCED, NOT_RUN):
        return AuthorsOutcome(first)
    for definition, columns in definitions:
        again = claim.check(authors.redefined(columns))
        if again.verdict == REPRODUCED:
            reason = f"under {definition}: {again.reason}"
            alike = claim.check(gpal.redefined(columns))
            return AuthorsOutcome(Outcome(again.ours, again.verdict, reason), definition, alike)
    tried = ", ".join(definition for definition, _ in definitions)
    return AuthorsOutcome(
        Outcome(first.ours, first.verdict, f"{first.reason}; missed under {tried} too")
    )


def reference_line(missed: pd.DataFrame, authors_trials: int) -> str:
    """The headline's line on whose misses they are: of the claims not reproduced
    (``missed``, with their causes and authors' cells), how many the authors' scripts,
    run here on ``authors_trials`` trials, miss too, how many both implementations
    reproduce under the scripts' definitions, how many gpal alone misses (shown to be
    documented departures, or open), and how many their runs could not check."""
    ran = missed.authors != "not run"
    shared = int((missed.cause == REFERENCE).sum())
    alike = int((ran & (missed.cause == DEFINITION)).sum())
    departures = int((missed.cause == DEPARTURE).sum())
    differs = int((missed.cause == GPAL_DIFFERS).sum())
    return (
        f"The authors' own scripts, run here ({authors_trials} trials), miss {shared} of the "
        f"{len(missed)} as gpal does; both reproduce {alike} under the scripts' definitions; "
        f"gpal alone misses {departures + differs}: documented departures {departures} "
        f"(gpal with the scripts' choices reproduces them), open {differs} (docs/reference.md); "
        f"{int((~ran).sum())} compare configurations or surfaces the scripts were not run on."
    )


def authors_cell(authors: AuthorsOutcome | None) -> str:
    """The *authors' scripts* column: the same check on the reference run's trials."""
    if authors is None or authors.outcome.verdict == NOT_RUN:
        return "not run"
    return f"{authors.outcome.ours} ({authors.outcome.verdict})"


def _whose_miss(
    explain_miss: Callable[[], Cause], authors: AuthorsOutcome | None
) -> tuple[str, str]:
    """The cause and evidence of a claim gpal misses (see :func:`verdict_row`)."""
    if authors is None or authors.outcome.verdict == NOT_RUN:
        found = explain_miss()
        return found.kind, found.evidence
    theirs, alike = authors.outcome, authors.gpal_alike
    if theirs.verdict in (PARTLY, NOT):
        reason = f"; {theirs.reason}" if theirs.reason else ""
        return (
            REFERENCE,
            f"the authors' scripts, run here, miss it too: {authors_cell(authors)}{reason}",
        )
    if alike is not None and alike.verdict == REPRODUCED:
        return DEFINITION, (
            f"both implementations reproduce it under {authors.definition}: "
            f"gpal {alike.ours}, the authors' scripts {theirs.ours}"
        )
    found = explain_miss()
    as_run = f"on gpal's trials as run: {found.kind}, {found.evidence}"
    if authors.choice is not None:
        label, chosen = authors.choice
        shown = f"with the scripts' choice, {label}: gpal {chosen.ours} ({chosen.verdict})"
        if chosen.verdict == REPRODUCED:
            return DEPARTURE, f"a documented departure of gpal's; {shown}; {as_run}"
        as_run = f"{shown}; {as_run}"
    return GPAL_DIFFERS, f"the authors' scripts reproduce it ({authors_cell(authors)}); {as_run}"


def verdict_row(
    outcome: Outcome, explain_miss: Callable[[], Cause], authors: AuthorsOutcome | None = None
) -> dict[str, str]:
    """A checked claim's table cells: ours, the authors' scripts' (``authors``: the same
    check on their trials, None where they were not run), verdict and reason, and for a
    claim not reproduced the cause and evidence. Where the scripts were run, they decide
    first whose miss it is (:data:`gpal.studies.causes.REFERENCE_CAUSES`): they miss it too
    (*reference*), or both reproduce it under the same one of the scripts' definitions
    (*definition*), or gpal does with the scripts' choices (*departure*), or they
    reproduce it and gpal does not (*gpal differs*); otherwise,
    or after that, ``explain_miss`` finds the cause on gpal's results."""
    cause, evidence = "", ""
    if outcome.verdict in (PARTLY, NOT):
        cause, evidence = _whose_miss(explain_miss, authors)
    return {
        "ours": outcome.ours,
        "authors": authors_cell(authors),
        "verdict": outcome.verdict,
        "reason": outcome.reason,
        "cause": cause,
        "evidence": evidence,
    }
