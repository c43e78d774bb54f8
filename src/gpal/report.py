"""The reproduction report: the paper's claims beside what this pipeline measured.

Every claim below carries the paper's own wording and quoted values (the only things
typed by hand); every other number is computed from ``results/gpal.duckdb``. Verdict
rules, applied the same way to every claim:

* a quoted range: *reproduced* if our median lies inside it, *partly* if our
  min-max range overlaps it, *not* otherwise (also *not* if no trial converged);
* a rate ("all", "100 %", "never"): *reproduced* if it holds for every named
  configuration, *partly* if for at least half of them, *not* otherwise;
* a comparison ("less than every other"): on medians, *reproduced* if it holds
  against every competitor, *partly* if against at least half, *not* otherwise.

The reason column adds, where it explains a gap, the value under the authors'
script definitions (``compat_metrics``: RMSE over unvisited cells, squared-step
distance, their convergence rule; docs/algorithm.md D3, D4, D10).
"""

from __future__ import annotations

import base64
import html
import json
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd

from gpal.database import DatabaseError, connect_read_only
from gpal.files import atomic_path, write_text

REPRODUCED, PARTLY, NOT, NOT_RUN = "reproduced", "partly", "not", "not run"
Config = tuple[str, str]  # (strategy, horizon)
BLIND: tuple[Config, ...] = (
    ("spiral", "1"), ("spiral", "2"), ("spiral", "4"),
    ("boustrophedon", "1"), ("boustrophedon", "2"), ("boustrophedon", "5"),
    ("boustrophedon", "10"),
)  # fmt: skip
GPAL: tuple[Config, ...] = (("gpal", "1"), ("gpal", "3"), ("gpal", "global"))
NN, LOCAL, GLOBAL = GPAL
LABELS = {"1": "NN", "3": "local", "global": "global"}


def label(config: Config) -> str:
    strategy, horizon = config
    if strategy == "gpal":
        return f"GPAL {LABELS.get(horizon, horizon)}"
    return f"{strategy} {horizon} dx"


@dataclass(frozen=True)
class Outcome:
    ours: str
    verdict: str
    reason: str


ABSENT = Outcome("not run", NOT_RUN, "the configuration is not in this run's config")


@dataclass(frozen=True)
class Claim:
    """One checkable statement of the paper, and how to check it."""

    surface: str
    text: str  # the paper's wording
    paper: str  # the paper's value or range, as quoted
    check: Callable[[Results], Outcome]


class Results:
    """Per-trial metrics (ours and the scripts' definitions) of one database."""

    def __init__(self, con: duckdb.DuckDBPyConnection) -> None:
        self.trials = con.execute(
            "SELECT * FROM metrics JOIN compat_metrics USING (surface, strategy, horizon, seed)"
        ).df()
        self.trials["found_minimum"] = self.trials["min_error"].abs() < 1e-9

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

    def rate(self, surface: str, config: Config, column: str = "converged") -> float:
        rows = self.rows(surface, config)
        return float(rows[column].astype(bool).mean()) if len(rows) else float("nan")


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
) -> Callable[[Results], Outcome]:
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

    return check


def rates(
    surface: str, configs: Sequence[Config], want: float, column: str = "converged"
) -> Callable[[Results], Outcome]:
    """Every configuration's rate of ``column`` equals ``want`` (1 = always, 0 = never)."""

    def check(r: Results) -> Outcome:
        present = r.present(surface, configs)
        if not present:
            return ABSENT
        got = {c: r.rate(surface, c, column) for c in present}
        ours = ", ".join(f"{label(c)} {100 * v:.0f}%" for c, v in got.items())
        compat = ", ".join(
            f"{label(c)} {100 * r.rate(surface, c, 'compat_converged'):.0f}%" for c in present
        )
        reason = f"scripts' convergence rule: {compat}" if column == "converged" else ""
        return Outcome(ours, share_verdict([abs(v - want) < 1e-9 for v in got.values()]), reason)

    return check


def only(
    surface: str, winners: Sequence[Config], column: str = "converged", full: bool = True
) -> Callable[[Results], Outcome]:
    """Only ``winners`` have the property: with ``full``, winners always (rate 1) and
    the others not always (rate < 1); without, winners sometimes and the others never."""

    def check(r: Results) -> Outcome:
        everyone = r.present(surface, (*BLIND, *GPAL))
        got = {c: r.rate(surface, c, column) for c in everyone}
        hits = [
            (got[c] == 1.0 if full else got[c] > 0)
            if c in winners
            else (got[c] < 1.0 if full else got[c] == 0)
            for c in everyone
        ]
        ours = ", ".join(f"{label(c)} {100 * v:.0f}%" for c, v in got.items())
        return Outcome(
            ours, share_verdict(hits), f"{sum(hits)} of {len(hits)} configurations as claimed"
        )

    return check


def lowest(
    surface: str, target: Config, column: str, rivals: Sequence[Config], compat: str | None = None
) -> Callable[[Results], Outcome]:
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
            return Outcome(f"{label(target)}: none converged", NOT, "no value to compare")
        hits = [mine < v for v in others.values()]
        beaten_by = [label(c) for c, v in others.items() if v <= mine]
        ours = f"{label(target)} median {mine:.3g}; best rival " + (
            f"{min(others.values()):.3g}" if others else "none"
        )
        reason = (
            "lower than every rival" if not beaten_by else f"not lower than {', '.join(beaten_by)}"
        )
        if compat:
            alt = r.median(surface, target, compat)
            alt_others = [r.median(surface, c, compat) for c in others]
            wins = sum(alt < v for v in alt_others if np.isfinite(v))
            reason += f"; scripts' definitions: lower than {wins} of {len(alt_others)}"
        return Outcome(ours, share_verdict(hits), reason)

    return check


def ratio_range(
    surface: str,
    target: Config,
    rivals: Sequence[Config],
    column: str,
    lo: float,
    hi: float,
    minus_one: bool = False,
) -> Callable[[Results], Outcome]:
    """Ratios of the target's median ``column`` to each converged rival's median, in %."""

    def check(r: Results) -> Outcome:
        if not len(r.rows(surface, target)):
            return ABSENT
        mine = r.median(surface, target, column)
        ratios = []
        for rival in r.present(surface, rivals):
            theirs = r.median(surface, rival, column)
            if np.isfinite(theirs) and theirs > 0 and np.isfinite(mine):
                ratios.append(100 * (mine / theirs - (1 if minus_one else 0)))
        values = np.asarray(ratios)
        return Outcome(
            describe(values, unit="%"),
            range_verdict(values, lo, hi),
            f"{values.size} converged rival configuration(s)",
        )

    return check


def noise_penalty(lo: float, hi: float) -> Callable[[Results], Outcome]:
    """Median converged RMSE, noisy minus noiseless parabola, per GPAL horizon."""

    def check(r: Results) -> Outcome:
        deltas = np.asarray(
            [
                r.median("parabola_noisy", c, "rmse_at_converge")
                - r.median("parabola", c, "rmse_at_converge")
                for c in GPAL
            ]
        )
        deltas = deltas[np.isfinite(deltas)]
        return Outcome(describe(deltas), range_verdict(deltas, lo, hi), "per GPAL horizon, medians")

    return check


def identical_blind(surface: str) -> Callable[[Results], Outcome]:
    """Science-blind trials of one configuration give the same metrics for every seed."""

    def check(r: Results) -> Outcome:
        hits = []
        for c in r.present(surface, BLIND):
            rows = r.rows(surface, c)
            hits.append(rows[["final_rmse", "distance_total"]].nunique().max() == 1)
        return Outcome(
            f"{sum(hits)} of {len(hits)} configurations identical across seeds",
            share_verdict(hits),
            "a fixed path on a noiseless surface gives the same data for every seed",
        )

    return check


def horizon_trend() -> Callable[[Results], Outcome]:
    """Per surface: GPAL NN beats local, and local beats global, in median samples,
    distance and RMSE until convergence."""

    def check(r: Results) -> Outcome:
        hits, notes = [], []
        for surface in sorted(r.trials.surface.unique()):
            for column in ("samples_to_converge", "distance_to_converge", "rmse_at_converge"):
                med = [r.median(surface, c, column) for c in GPAL]
                if all(np.isfinite(med)):
                    hits.append(med[0] <= med[1] <= med[2])
                    if not hits[-1]:
                        notes.append(f"{surface}/{column.split('_')[0]}")
        ours = f"NN <= local <= global in {sum(hits)} of {len(hits)} (surface, metric) pairs"
        return Outcome(ours, share_verdict(hits), "fails: " + ", ".join(notes) if notes else "")

    return check


def gpal_vs_blind() -> Callable[[Results], Outcome]:
    """GPAL configurations converge and find the minimum more often than science-blind."""

    def check(r: Results) -> Outcome:
        t = r.trials
        gp = t[t.strategy == "gpal"]
        blind = t[t.strategy.isin({"spiral", "boustrophedon"})]
        conv = (gp.converged.mean(), blind.converged.mean())
        found = (gp.found_minimum.mean(), blind.found_minimum.mean())
        hits = [conv[0] > conv[1], found[0] > found[1]]
        ours = (
            f"convergence GPAL {100 * conv[0]:.0f}% vs blind {100 * conv[1]:.0f}%; "
            f"minimum found GPAL {100 * found[0]:.0f}% vs blind {100 * found[1]:.0f}%"
        )
        return Outcome(ours, share_verdict(hits), "over all surfaces")

    return check


SAMPLES, DISTANCE, RMSE = "samples_to_converge", "distance_to_converge", "rmse_at_converge"
C_SAMPLES, C_DISTANCE, C_RMSE = "compat_samples", "compat_distance", "compat_rmse"

CLAIMS: tuple[Claim, ...] = (
    # noiseless parabola
    Claim("parabola", "All exploration strategies are able to converge.", "100 % of trials",
          rates("parabola", (*BLIND, *GPAL), 1.0)),
    Claim("parabola", "The local GPAL strategy needs between 54 – 107 samples to learn the surface "
          "well (12% - 24%).", "54-107 samples", in_range("parabola", LOCAL, SAMPLES, 54, 107,
                                                           compat=C_SAMPLES)),
    Claim("parabola", "The GPAL local strategy travels less distance (1 – 1.95 km) than any other "
          "strategy", "1-1.95 km", in_range("parabola", LOCAL, DISTANCE, 1.0, 1.95,
                                           compat=C_DISTANCE, unit=" km")),
    Claim("parabola", "... travels less distance ... than any other strategy", "lowest distance",
          lowest("parabola", LOCAL, DISTANCE, (*BLIND, *GPAL), compat=C_DISTANCE)),
    Claim("parabola", "The GPAL local strategy consistently converges to less RMS error (0.011 – "
          "0.024)", "0.011-0.024", in_range("parabola", LOCAL, RMSE, 0.011, 0.024, compat=C_RMSE)),
    Claim("parabola", "... converges to less RMS error ... than any other strategy", "lowest RMSE",
          lowest("parabola", LOCAL, RMSE, (*BLIND, *GPAL), compat=C_RMSE)),
    Claim("parabola", "All strategies can precisely locate the global minimum.", "100 % of trials",
          rates("parabola", (*BLIND, *GPAL), 1.0, column="found_minimum")),
    Claim("parabola", "The spiral and Boustrephedon strategies result in identical models (no "
          "variance in box-whisker plots)", "identical across trials", identical_blind("parabola")),
    # noisy parabola
    Claim("parabola_noisy", "the GPAL strategies converge at significantly less samples than the "
          "naïve spiral and Boustrephedon 1Δx strategy", "GPAL < 1 dx",
          lowest("parabola_noisy", LOCAL, SAMPLES, (("spiral", "1"), ("boustrophedon", "1")),
                 compat=C_SAMPLES)),
    Claim("parabola_noisy", "but at a similar number of samples than the 2Δx strategies",
          "similar (read as 75-125 %)",
          ratio_range("parabola_noisy", LOCAL, (("spiral", "2"), ("boustrophedon", "2")), SAMPLES,
                      75, 125)),
    Claim("parabola_noisy", "the increase in error from the noiseless to noisy converged RMS error "
          "only raised 0.04", "+0.04 (read as 0.02-0.06)", noise_penalty(0.02, 0.06)),
    Claim("parabola_noisy", "All strategies can precisely locate the global minimum.",
          "100 % of trials", rates("parabola_noisy", (*BLIND, *GPAL), 1.0, column="found_minimum")),
    # noiseless Townsend
    Claim("townsend", "Only the GPAL local exploration strategy converged in 100% of the trials.",
          "local 100 %, others < 100 %", only("townsend", (LOCAL,))),
    Claim("townsend", "The global GPAL exploration strategy never converged.", "0 %",
          rates("townsend", (GLOBAL,), 0.0)),
    Claim("townsend", "Spiral and Boustrephedon converge in the 2Δx trial", "2 dx converge",
          rates("townsend", (("spiral", "2"), ("boustrophedon", "2")), 1.0)),
    Claim("townsend", "... converge in the 2Δx trial (the other science-blind horizons do not)",
          "others 0 %", rates("townsend", [c for c in BLIND if c[1] != "2"], 0.0)),
    Claim("townsend", "GPAL local strategy converged after sampling 11 – 26% of the total samples",
          "11-26 %", in_range("townsend", LOCAL, "fraction_to_converge", 11, 26, scale=100,
                              unit="%")),
    Claim("townsend", "The GPAL local strategy only needed 21 – 51 % of the distance of the Spiral "
          "or Boustrephedon strategy.", "21-51 %",
          ratio_range("townsend", LOCAL, BLIND, DISTANCE, 21, 51)),
    Claim("townsend", "The converged RMS error of the local GPAL strategy is 25 – 136% more error "
          "than the Spiral and Boustrephedon strategies", "+25-136 %",
          ratio_range("townsend", LOCAL, BLIND, RMSE, 25, 136, minus_one=True)),
    # noisy Townsend
    Claim("townsend_noisy", "the GPAL local strategy consistently converges 100% of the time",
          "100 %", rates("townsend_noisy", (LOCAL,), 1.0)),
    Claim("townsend_noisy", "Only the local GPAL strategy can precisely locate the global minimum.",
          "only local", only("townsend_noisy", (LOCAL,), column="found_minimum", full=False)),
    # lunar 3 km
    Claim("lunar_3km", "the NN strategy requires 35 – 66 samples (20% - 39%) to converge",
          "35-66 samples", in_range("lunar_3km", NN, SAMPLES, 35, 66, compat=C_SAMPLES)),
    Claim("lunar_3km", "The local strategy needs 52 – 76 samples (31% - 45%)", "52-76 samples",
          in_range("lunar_3km", LOCAL, SAMPLES, 52, 76, compat=C_SAMPLES)),
    Claim("lunar_3km", "The global strategy requires 48 – 70 samples (28% - 41%) to converge.",
          "48-70 samples", in_range("lunar_3km", GLOBAL, SAMPLES, 48, 70, compat=C_SAMPLES)),
    Claim("lunar_3km", "the NN horizon performed significantly better than the local strategy, "
          "reducing the distance necessary by (17% - 54%)", "17-54 % less",
          ratio_range("lunar_3km", NN, (LOCAL,), DISTANCE, -54, -17, minus_one=True)),
    Claim("lunar_3km", "the only science-blind method to converge is the spiral method for fine "
          "resolution maps (1Δx and 2Δx)", "spiral 1, 2 dx only",
          only("lunar_3km", (("spiral", "1"), ("spiral", "2"), *GPAL), full=False)),
    Claim("lunar_3km", "the GPAL strategies can consistently identify the global minimum location, "
          "whereas the science-blind strategies cannot.", "GPAL yes, blind no",
          only("lunar_3km", GPAL, column="found_minimum")),
    Claim("lunar_3km", "The NN strategy converged to RMS error values lower than the local "
          "strategy.", "NN < local", lowest("lunar_3km", NN, RMSE, (LOCAL,), compat=C_RMSE)),
    # lunar 6 km
    Claim("lunar_6km", "All GPAL strategies guaranteed convergence.", "100 %",
          rates("lunar_6km", GPAL, 1.0)),
    Claim("lunar_6km", "The NN strategy outperformed the other strategies in sampling",
          "NN fewest samples", lowest("lunar_6km", NN, SAMPLES, (*BLIND, *GPAL), compat=C_SAMPLES)),
    Claim("lunar_6km", "The NN strategy outperformed the other strategies in ... distance",
          "NN shortest distance",
          lowest("lunar_6km", NN, DISTANCE, (*BLIND, *GPAL), compat=C_DISTANCE)),
    Claim("lunar_6km", "The GPAL strategies needed less samples to converge than the naïve 1Δx "
          "strategies", "GPAL < 1 dx",
          lowest("lunar_6km", LOCAL, SAMPLES, (("spiral", "1"), ("boustrophedon", "1")))),
    Claim("lunar_6km", "The RMS error showed the NN strategy converged on the least amount of "
          "error", "NN lowest RMSE", lowest("lunar_6km", NN, RMSE, (*BLIND, *GPAL), compat=C_RMSE)),
    # conclusions
    Claim("all", "the smallest prediction and waypoint horizons yielded ... faster convergence, "
          "shorter traverse distances, and better model predictions.", "NN best, global worst",
          horizon_trend()),
    Claim("all", "the greedy GPAL exploration strategies offered more guarantees of RMS error "
          "convergence ... and consistent global minimum identification", "GPAL > blind",
          gpal_vs_blind()),
)  # fmt: skip


SURFACE_TITLES = {
    "parabola": "Noiseless parabola",
    "parabola_noisy": "Noisy parabola",
    "townsend": "Noiseless Townsend",
    "townsend_noisy": "Noisy Townsend",
    "lunar_3km": "Lunar crater, 3 km",
    "lunar_6km": "Lunar crater, 6 km",
    "all": "Conclusions (all surfaces)",
}


def evaluate(con: duckdb.DuckDBPyConnection) -> pd.DataFrame:
    """One row per claim whose surface is in the database: claim, paper, ours, verdict."""
    results = Results(con)
    rows = []
    for claim in CLAIMS:
        if claim.surface != "all" and not results.has(claim.surface):
            continue
        outcome = claim.check(results)
        rows.append(
            {
                "surface": claim.surface,
                "claim": claim.text,
                "paper": claim.paper,
                "ours": outcome.ours,
                "verdict": outcome.verdict,
                "reason": outcome.reason,
            }
        )
    return pd.DataFrame(rows, columns=["surface", "claim", "paper", "ours", "verdict", "reason"])


TRUTH_FREE_SQL = """
SELECT surface,
       count(*) AS trials,
       avg(CASE WHEN loo_converged = converged THEN 1.0 ELSE 0.0 END) AS agreement,
       count(*) FILTER (WHERE converged) AS truth_converged,
       count(*) FILTER (WHERE loo_converged) AS loo_converged,
       median(loo_samples_to_converge - samples_to_converge)
           FILTER (WHERE converged AND loo_converged) AS median_lag_samples
FROM metrics GROUP BY surface ORDER BY surface
"""


def truth_free(con: duckdb.DuckDBPyConnection) -> pd.DataFrame:
    """How often the LOO-RMSE settling rule agrees with the truth-based verdict."""
    return con.execute(TRUTH_FREE_SQL).df()


def headline(
    claims: pd.DataFrame,
    loo: pd.DataFrame,
    n_trials: int,
    fit_modes: str,
    unchecked: Sequence[str] = (),
) -> list[str]:
    """Three lines that summarise the report (regenerated with it); ``unchecked`` names
    the paper's surfaces this run has no trials of, whose claims are left out."""
    claims = claims[claims.verdict != NOT_RUN]
    left_out = (
        f"; claims on {', '.join(unchecked)} not checked: no trials in this run"
        if unchecked
        else ""
    )
    counts = claims.verdict.value_counts()
    per_surface = (
        claims[claims.surface != "all"]
        .groupby("surface")
        .verdict.apply(lambda v: (v == REPRODUCED).mean())
    )
    best = per_surface.idxmax() if len(per_surface) else "none"
    worst = per_surface.idxmin() if len(per_surface) else "none"
    agreement = float((loo.agreement * loo.trials).sum() / loo.trials.sum()) if len(loo) else 0
    lag = loo.median_lag_samples.dropna()
    return [
        f"Of {len(claims)} checkable claims, {counts.get(REPRODUCED, 0)} reproduced, "
        f"{counts.get(PARTLY, 0)} partly, {counts.get(NOT, 0)} not "
        f"({n_trials} trials, GP fit mode {fit_modes}, no parameter tuned){left_out}.",
        f"Best reproduced: {SURFACE_TITLES.get(best, best)} "
        f"({100 * per_surface.get(best, 0):.0f}% of its claims); weakest: "
        f"{SURFACE_TITLES.get(worst, worst)} ({100 * per_surface.get(worst, 0):.0f}%).",
        f"Truth-free convergence (LOO RMSE, same settling rule) agrees with the truth-based "
        f"verdict in {100 * agreement:.0f}% of trials"
        + (f", settling a median {lag.median():+.0f} samples later." if len(lag) else "."),
    ]


#: How the report says "converged" and "best trial" (docs/algorithm.md "Metrics").
CONVERGED_TEXT = (
    "A trial *converged* when its global RMSE against the truth settled: from some model "
    "on, every later model's RMSE stays within a band of 2 % of (e0 - ef) around the final "
    "RMSE ef, for at least min_settled models (default 10) before the budget ran out, and "
    "e0 > ef. Samples, distance and RMSE until convergence are those of the first settled "
    "model; a trial that never settled has none."
)
BEST_TRIAL_TEXT = (
    "The *best trial* of a strategy on a surface (example figures, animations) is a "
    "converged one if any converged, with the lowest RMSE upon convergence (else the "
    "lowest final RMSE), ties broken by the smaller horizon, then the smaller seed."
)


@dataclass(frozen=True)
class Part:
    """One piece of the report: a heading, a paragraph, a bullet list, a table or a figure,
    written once and rendered both as Markdown and as HTML."""

    kind: str  # "h1", "h2", "p", "ul", "table", "img"
    value: object


def _md(parts: Sequence[Part]) -> str:
    lines: list[str] = []
    for part in parts:
        if part.kind in ("h1", "h2"):
            lines += [f"{'#' * int(part.kind[1])} {part.value}", ""]
        elif part.kind == "p":
            lines += [str(part.value), ""]
        elif part.kind == "ul":
            lines += [*[f"- {item}" for item in part.value], ""]  # type: ignore[attr-defined]
        elif part.kind == "table":
            lines += [part.value.to_markdown(index=False, floatfmt=".3g"), ""]  # type: ignore[attr-defined]
        else:
            lines += [f"![{Path(str(part.value)).stem}]({part.value})", ""]
    return "\n".join(lines)


HTML_STYLE = """
body { font-family: sans-serif; margin: 1.5em; max-width: 80em; line-height: 1.4; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.5em; vertical-align: top; text-align: left; }
th { background: #eee; }
td.verdict-reproduced { background: #d9f2d9; }
td.verdict-partly { background: #fff2cc; }
td.verdict-not { background: #f8d7da; }
img { max-width: 100%; }
"""


def _html_text(text: str) -> str:
    """Escaped text with Markdown's `code` and *emphasis* kept."""

    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*([^*]+)\*", r"<em>\1</em>", out)


def _html_table(frame: pd.DataFrame) -> str:

    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in frame.columns)
    rows = []
    for row in frame.itertuples(index=False):
        cells = []
        for column, value in zip(frame.columns, row, strict=True):
            text = f"{value:.3g}" if isinstance(value, float) else str(value)
            css = f' class="verdict-{value}"' if column == "verdict" else ""
            cells.append(f"<td{css}>{html.escape(text)}</td>")
        rows.append(f"<tr>{''.join(cells)}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


def render_html(parts: Sequence[Part], title: str, base: Path) -> str:
    """A self-contained HTML page of ``parts``: figures (paths relative to ``base``) are
    embedded as data URIs, so the page reads the same inside ``snakemake --report``."""

    body = []
    for part in parts:
        if part.kind in ("h1", "h2"):
            body.append(f"<{part.kind}>{_html_text(str(part.value))}</{part.kind}>")
        elif part.kind == "p":
            body.append(f"<p>{_html_text(str(part.value))}</p>")
        elif part.kind == "ul":
            items = "".join(f"<li>{_html_text(str(i))}</li>" for i in part.value)  # type: ignore[attr-defined]
            body.append(f"<ul>{items}</ul>")
        elif part.kind == "table":
            body.append(_html_table(part.value))  # type: ignore[arg-type]
        else:
            figure = base / str(part.value)
            if figure.exists():
                data = base64.b64encode(figure.read_bytes()).decode()
                body.append(f'<p><img alt="{figure.stem}" src="data:image/png;base64,{data}"></p>')
            else:
                body.append(f"<p>(figure {part.value} not drawn in this run)</p>")
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{title}</title>'
        f"<style>{HTML_STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )


def run_facts(con: duckdb.DuckDBPyConnection) -> dict[str, object]:
    """What produced the results: fit mode(s), trial count, commit(s), gpal version, and
    the date the database was built (so a report rebuilt from it is the same)."""

    trials = con.execute("SELECT fit_mode, git_commit, gpal_version FROM trials").df()
    tables = {row[0] for row in con.execute("SELECT table_name FROM duckdb_tables()").fetchall()}
    if "build" not in tables:
        raise DatabaseError(
            "the database has no build table (it predates gpal's current schema): "
            "rebuild it with `gpal build-db` (or `snakemake -j2`)"
        )
    (built,) = con.execute("SELECT max(built_utc) FROM build").fetchone()  # type: ignore[misc]
    commits = sorted({str(c) for c in trials.git_commit.dropna()})
    return {
        "fit_modes": ", ".join(sorted({str(m) for m in trials.fit_mode.dropna()})),
        "trials": len(trials),
        "commit": ", ".join(c[:12] for c in commits) or "unknown",
        "gpal_version": ", ".join(sorted({str(v) for v in trials.gpal_version.dropna()})),
        "date": built.strftime("%Y-%m-%d %H:%M UTC"),
    }


def write_report(
    database: Path,
    out_md: Path,
    out_csv: Path,
    out_headline: Path,
    out_html: Path | None = None,
    out_facts: Path | None = None,
) -> None:
    """Write the Markdown report, its CSV twin and the three-line headline; with
    ``out_html`` the same report as a self-contained HTML page (for ``snakemake
    --report``), with ``out_facts`` the run's facts as JSON (for the report's landing
    text)."""

    with connect_read_only(database) as con:
        claims = evaluate(con)
        loo = truth_free(con)
        trials = con.execute("SELECT surface, fit_mode FROM trials").df()
        facts = run_facts(con)
    n_trials = len(trials)
    modes = ", ".join(map(str, trials.fit_mode.drop_duplicates()))
    run_surfaces = set(trials.surface)
    unchecked = [s for s in SURFACE_TITLES if s != "all" and s not in run_surfaces]
    lines = headline(claims, loo, n_trials, modes, unchecked)
    parts = [
        Part("h1", "Reproduction report"),
        Part(
            "p",
            f"Generated by `snakemake reproduction` from `{database}`: {n_trials} trials, "
            f"GP fit mode {modes}, commit {facts['commit']}, database built {facts['date']}."
            " Every number below is computed from the database; only the paper's quoted "
            "values (column *paper*, with the paper's wording in *claim*) are typed. Verdict "
            "rules: see `src/gpal/report.py`.",
        ),
        Part("ul", lines),
        Part("p", CONVERGED_TEXT),
    ]
    for surface, title in SURFACE_TITLES.items():
        section = claims[claims.surface == surface].drop(columns="surface")
        if section.empty:
            continue
        parts += [Part("h2", title), Part("table", section)]
        if surface != "all":
            parts.append(Part("img", f"figures/{surface}_learning_curves.png"))
    parts += [
        Part("h2", "Can model error converge without a true reference model?"),
        Part(
            "p",
            "The settling rule applied to the leave-one-out RMSE (computed from the GP alone) "
            "against the rule applied to the true RMSE, per surface:",
        ),
        Part("table", loo),
    ]
    write_text(out_md, _md(parts))
    if out_html is not None:
        write_text(out_html, render_html(parts, "Reproduction report", Path(out_md).parent))
    if out_facts is not None:
        write_text(out_facts, json.dumps(facts, indent=2, sort_keys=True) + "\n")
    with atomic_path(out_csv) as tmp:
        claims.to_csv(tmp, index=False)
    write_text(out_headline, "\n".join(lines) + "\n")


def replace_block(readme: Path, block: str, lines: Sequence[str]) -> None:
    """Replace the README block between ``<!-- {block}:start -->`` and ``<!-- {block}:end -->``
    with ``lines``, one bullet each (one README holds several generated blocks)."""
    start, end = f"<!-- {block}:start -->", f"<!-- {block}:end -->"
    text = readme.read_text()
    if start not in text or end not in text:
        raise ValueError(f"{readme} has no {start} ... {end} block: add one")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    body = "".join(f"- {line}\n" for line in lines if line)
    write_text(readme, f"{head}{start}\n{body}{end}{tail}")


def update_readme(readme: Path, headline_file: Path, block: str = "headline") -> None:
    """The README block ``block`` from a headline file (one line per bullet)."""
    replace_block(readme, block, headline_file.read_text().splitlines())
