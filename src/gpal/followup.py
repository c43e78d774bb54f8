"""The follow-up study's section: its metrics tables, its figures and its stated findings.

The follow-up (Akemoto et al., "Cost-Aware Query Policies in Active Learning for
Efficient Autonomous Robotic Exploration", arXiv 2411.00137) compares three query
policies, which are strategies here (docs/algorithm.md "Strategies"):

* distance-constrained variance at a horizon of h dx: ``gpal_jump`` at horizon h;
* conventional (unconstrained) variance: ``gpal_jump`` at horizon ``global``;
* distance-normalized variance: ``gpal_norm``.

Its per-trial metrics are the view ``followup_metrics`` (``sql/followup.sql``); the
tables give their means per policy and surface (its Tables IV-VI), the figures mean
NRMSE against mean samples and mean distance (its Figs. 6-7). Each stated finding is a
claim checked with the rules of :mod:`gpal.checks` on the means, and a finding not
reproduced gets a measured cause (:mod:`gpal.causes`). Only the findings' wording and
the readings of "similar" are typed; every number is computed from the database.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd

from gpal.causes import CAUSES, Statistic
from gpal.checks import (
    ABSENT,
    NOT,
    NOT_RUN,
    PARTLY,
    REPRODUCED,
    Check,
    Claim,
    Config,
    Design,
    NoStatistic,
    Outcome,
    Results,
    explain,
    share_verdict,
    verdict_row,
)
from gpal.database_read import connect_read_only
from gpal.files import atomic_path, write_text
from gpal.horizons import horizon_key
from gpal.pages import Part, markdown, render_html
from gpal.strategies import declared_configs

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


def followup_results(con: duckdb.DuckDBPyConnection) -> Results:
    """The follow-up's per-trial metrics of one database."""
    trials = con.execute("SELECT * FROM followup_metrics").df()
    trials["horizon"] = trials["horizon"].astype(str)
    return Results(trials, label)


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

FINDING_COLUMNS = ["finding", "paper", "ours", "verdict", "reason", "cause", "evidence"]


def evaluate(results: Results) -> pd.DataFrame:
    """One row per finding: ours, verdict, and for a miss its cause and evidence."""
    rows = []
    for claim in FINDINGS:
        verdict = verdict_row(claim.check(results), partial(explain, claim, results, SQUARED_STEP))
        rows.append({"finding": claim.text, "paper": claim.paper, **verdict})
    return pd.DataFrame(rows, columns=FINDING_COLUMNS)


# --- tables and the section ----------------------------------------------------------

MEANS_SQL = f"""
SELECT surface, strategy, horizon, count(*) AS trials,
       {", ".join(f"avg({m}) AS {m}" for m in METRICS)}
FROM followup_metrics
GROUP BY surface, strategy, horizon
"""


def mean_tables(con: duckdb.DuckDBPyConnection) -> dict[str, pd.DataFrame]:
    """Per surface, the mean of every metric per policy (the follow-up's Tables IV-VI):
    the follow-up's policies in its order, then any other configuration of the run."""
    means = con.execute(MEANS_SQL).df()
    means["horizon"] = means["horizon"].astype(str)
    order = {c: k for k, c in enumerate(POLICIES)}
    tables = {}
    for surface, group in means.groupby("surface", sort=True):
        configs = list(zip(group.strategy, group.horizon, strict=True))
        group = group.assign(
            policy=[label(c) for c in configs],
            rank=[(order.get(c, len(order)), c[0], horizon_key(c[1])) for c in configs],
        )
        group = group.sort_values("rank")
        tables[str(surface)] = group[["policy", "trials", *METRICS]].reset_index(drop=True)
    return tables


def headline(findings: pd.DataFrame, n_trials: int, surfaces: Sequence[str]) -> list[str]:
    """Two lines that summarise the section: verdict counts, and causes of the misses."""
    checked = findings[findings.verdict != NOT_RUN]
    counts = checked.verdict.value_counts()
    missed = checked[checked.verdict.isin((PARTLY, NOT))]
    causes = missed.cause.value_counts()
    return [
        f"Follow-up study (arXiv 2411.00137): of {len(checked)} checkable findings, "
        f"{counts.get(REPRODUCED, 0)} reproduced, {counts.get(PARTLY, 0)} partly, "
        f"{counts.get(NOT, 0)} not ({n_trials} trials on {', '.join(surfaces) or 'no surface'}).",
        f"Causes of the {len(missed)} findings not reproduced: "
        + ", ".join(f"{cause} {causes.get(cause, 0)}" for cause in CAUSES)
        + ".",
    ]


INTRO = (
    "The follow-up's design run through this pipeline: distance-constrained variance "
    "(`gpal_jump` at 1, 2, 3, 5, 7 and 10 dx), conventional variance (`gpal_jump` "
    "global) and distance-normalized variance (`gpal_norm`, sigma(r) / ||r - p|| over the "
    "unvisited cells). Metrics per trial (view `followup_metrics`): e_c = e_f + 0.02 "
    "(e_0 - e_f); e_n = e_c / (y_max - y_min); i_c = samples at argmin |e_i - e_c| over "
    "the budget; d_c = distance travelled until then over the grid's side (Euclidean "
    "steps; d_c_sq with the scripts' squared steps); e_dc = e_n d_c; e_ic = e_n i_c. "
    "The tables give means over trials, as the follow-up's Tables IV-VI do."
)


def write_followup(
    database: Path,
    out_md: Path,
    out_csv: Path,
    out_headline: Path,
    out_html: Path | None = None,
    figures: Mapping[str, Path] | None = None,
) -> None:
    """Write the section (Markdown, and HTML for ``snakemake --report``), its findings as
    CSV and its two-line headline; ``figures`` (surface -> figure file) are shown under
    each surface's table."""
    with connect_read_only(database) as con:
        results = followup_results(con)
        tables = mean_tables(con)
        n_trials = int(con.execute("SELECT count(*) FROM followup_metrics").fetchone()[0])  # type: ignore[index]
    findings = evaluate(results)
    lines = headline(findings, n_trials, list(tables))
    parts = [
        Part("h1", "Follow-up study: cost-aware query policies"),
        Part("p", f"Generated from `{database}`. {INTRO}"),
        Part("ul", lines),
        Part("h2", "Stated findings"),
        Part("table", findings),
    ]
    for surface, table in tables.items():
        parts += [Part("h2", f"Means per policy: {surface}"), Part("table", table)]
        if figures and surface in figures:
            parts.append(Part("img", os.path.relpath(figures[surface], Path(out_md).parent)))
    write_text(out_md, markdown(parts))
    if out_html is not None:
        write_text(out_html, render_html(parts, "Follow-up study", Path(out_md).parent))
    with atomic_path(out_csv) as tmp:
        findings.to_csv(tmp, index=False)
    write_text(out_headline, "\n".join(lines) + "\n")
