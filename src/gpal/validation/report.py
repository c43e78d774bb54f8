"""The fast-vs-paper report: one Markdown section per part of the rule, the information
that explains it, and the headline lines the README shows."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from gpal.studies.pages import figure_line, markdown_table
from gpal.validation import rule as fit_rule
from gpal.validation import shadow
from gpal.validation.rule import METRICS, Cell, ChanceTest, SystematicTest, Verdict


def agreement_lines(paths: pd.DataFrame) -> list[str]:
    """The path-agreement table of the report, one row per (surface, horizon)."""
    rows = []
    for (surface, horizon), group in paths.groupby(["surface", "horizon"], sort=True):
        parted = group["parts_at"].dropna()
        if parted.empty:
            median, spread = "—", "—"
        else:
            median, spread = f"{parted.median():.0f}", f"{parted.min():.0f}-{parted.max():.0f}"
        rows.append(
            (
                surface,
                horizon,
                len(group),
                group["parts_at"].isna().sum(),
                median,
                spread,
                group["samples"].max(),
            )
        )
    columns = [
        "surface",
        "horizon",
        "trials",
        "identical paths",
        "parts at, median",
        "parts at, range",
        "samples per trial",
    ]
    return [
        "",
        "Path agreement (same seed in both modes): trials whose fast path is the paper path",
        "throughout, and the sample at which the others part (median, range):",
        "",
        *markdown_table(pd.DataFrame(rows, columns=columns), compact=True).splitlines(),
    ]


def _fmt(value: float) -> str:
    return "—" if value is None or not np.isfinite(value) else f"{value:.4g}"


def _md(frame: pd.DataFrame) -> str:
    return markdown_table(frame, ".4g", empty="(none)")


def cells_table(cells: Sequence[Cell], tests: Sequence[SystematicTest]) -> pd.DataFrame:
    """Parts 1 and 2 as one table: one row per cell, with its metric's part-1 result."""
    columns = [name for name in Cell.__dataclass_fields__ if name != "diffs"]
    frame = pd.DataFrame([c.__dict__ for c in cells], columns=columns)
    part1 = pd.DataFrame([t.__dict__ for t in tests]).rename(
        columns={"p": "metric_p", "p_holm": "metric_p_holm", "statistic": "metric_statistic",
                 "cells": "metric_cells"}
    )  # fmt: skip
    return frame.merge(part1, on="metric", how="left")


def part1_lines(tests: Sequence[SystematicTest]) -> list[str]:
    rows = pd.DataFrame(
        {
            "metric": [fit_rule.METRICS[t.metric] for t in tests],
            "cells": [t.cells for t in tests],
            "statistic (sum of mean diff / d)": [t.statistic for t in tests],
            "p": [t.p for t in tests],
            "Holm p": [t.p_holm for t in tests],
        }
    )
    ok = fit_rule.systematic_passed(tests)
    return [
        "## Part 1: no systematic difference",
        "",
        "Per metric, one stratified sign-flip test over its cells (every paired difference",
        f"keeps or flips its sign; {fit_rule.SYSTEMATIC_DRAWS:,} seeded draws; two-sided), Holm",
        f"over the metrics. Pass: no adjusted p below {fit_rule.ALPHA}. **{_word(ok)}**",
        "",
        _md(rows),
        "",
    ]


def _word(ok: bool | None) -> str:
    return "not run" if ok is None else ("pass" if ok else "FAIL")


def part2_lines(cells: Sequence[Cell], chance: ChanceTest, figure: str) -> list[str]:
    counted = [c for c in cells if c.counted]
    table = pd.DataFrame(
        {
            "surface": [c.surface for c in cells],
            "horizon": [c.horizon for c in cells],
            "metric": [fit_rule.METRICS[c.metric] for c in cells],
            "pairs": [c.pairs for c in cells],
            "d": [c.margin for c in cells],
            "mean diff": [c.mean_difference for c in cells],
            "shift": [c.shift for c in cells],
            "shift / d": [c.shift / c.margin if c.counted else np.nan for c in cells],
            "flag": ["yes" if c.flagged else "" for c in cells],
            "q": [c.q for c in cells],
            "sign-flip p": [c.shift_p for c in cells],
            "status": [("big shift" if c.big else c.status) for c in cells],
        }
    )
    return [
        "## Part 2: differences no larger than chance",
        "",
        "A cell is flagged when the Hodges-Lehmann shift of its paired differences (rate: the",
        "mean difference) exceeds its margin d; q is the chance of a flag under the cell's own",
        "sign flips (exact). Pass: flags <= the 95th percentile of a sum of Bernoulli(q), and",
        "no cell with |shift| > 2 d and an exact sign-flip p (of its mean difference) below",
        f"{fit_rule.ALPHA} / cells.",
        "",
        f"- counted cells: {chance.cells} of {len(cells)} ({len(cells) - len(counted)} n/a: "
        f"fewer than {fit_rule.MIN_PAIRS} pairs where both modes converged)",
        f"- flagged: {chance.flagged}; expected by chance {chance.expected:.2f}; 95th percentile "
        f"{chance.limit}",
        f"- big significant shifts: {chance.big}",
        f"- **{_word(chance.passed)}**",
        "",
        figure_line("shift per cell", figure),
        "",
        _md(table),
        "",
    ]


def part3_lines(claims: pd.DataFrame | None) -> list[str]:
    head = ["## Part 3: same conclusions", ""]
    if claims is None:
        return [*head, "Not run: no reproduction tables of both modes were given.", ""]
    agree = int(claims["agree"].sum())
    ok = agree >= fit_rule.MIN_AGREEING_CLAIMS
    differ = claims[~claims["agree"]].drop(columns="agree")
    return [
        *head,
        "The reproduction report's claims from a paper-mode and a fast-mode run of the",
        "default grid on the same surfaces. Pass: at least "
        f"{fit_rule.MIN_AGREEING_CLAIMS} claims with the same verdict.",
        "",
        f"- same verdict: {agree} of {len(claims)} claims: **{_word(ok)}**",
        "",
        "Claims whose verdicts differ, with both values:",
        "",
        _md(differ),
        "",
    ]


def part4_lines(points: pd.DataFrame | None, figure: str) -> list[str]:
    head = ["## Part 4: Townsend, fast against shadow paper fits", ""]
    if points is None:
        return [*head, "Not run: no shadow-fit tables were given.", ""]
    result = shadow.summary(points)
    return [
        *head,
        "At every shadow point (every N-th sample count past the dense-refit phase), a paper",
        "fit on the fast trial's own data, which never steers.",
        "Pass: |RMSE_fast - RMSE_paper| / RMSE_paper <= "
        f"{shadow.TOLERANCE:.2f} at {shadow.SHARE:.0%} of the points or more.",
        "",
        f"- points: {result['points']}; within tolerance: {result['within']} "
        f"({_fmt(100 * result['share'])} %); worst {_fmt(100 * result['worst'])} %: "
        f"**{_word(result['passed'] if result['points'] else False)}**",
        f"- same next cell (information): {_fmt(100 * result['same_next'])} % of points",
        "",
        figure_line("shadow fits", figure),
        "",
        _md(shadow.by_trial(points)) if not points.empty else "(no points)",
        "",
    ]


def information_lines(metrics: pd.DataFrame, paths: pd.DataFrame) -> list[str]:
    out = ["## Information (not part of the verdict)", ""]
    if not metrics.empty:
        rates = metrics.groupby(["surface", "horizon", "mode"])["converged"].mean().unstack()
        out += ["Convergence rate per mode:", "", _md(rates.reset_index()), ""]
    if not paths.empty:
        out += agreement_lines(paths)
    return out


def markdown(
    verdict: Verdict,
    seeds: str,
    tests: Sequence[SystematicTest],
    cells: Sequence[Cell],
    chance: ChanceTest,
    claims: pd.DataFrame | None,
    points: pd.DataFrame | None,
    information: list[str],
    figures: Mapping[str, str],
) -> str:
    """The benchmark's report: the verdict, each part with its figure (``figures``: the
    files of kind ``cells`` and ``shadow``, beside the report), then information."""
    out = [
        "# fast vs paper fit mode",
        "",
        verdict.line(),
        "",
        f"gpal trials on seeds {seeds} in both fit modes, paired by seed (same start cell and",
        "noise). The rule, its margins and why: docs/fit_modes.md.",
        "",
        *part1_lines(tests),
        *part2_lines(cells, chance, figures["cells"]),
        *part3_lines(claims),
        *part4_lines(points, figures["shadow"]),
        *information,
        "",
        verdict.line(),
        "",
    ]
    return "\n".join(out)


def headline_lines(
    verdict: Verdict,
    seeds: str,
    tests: Sequence[SystematicTest],
    chance: ChanceTest,
    claims: pd.DataFrame | None,
    points: pd.DataFrame | None,
) -> list[str]:
    """The README's fast-vs-paper block: the verdict and one line per part."""
    tested = [t for t in tests if np.isfinite(t.p_holm)]
    smallest = min(tested, key=lambda t: t.p_holm) if tested else None
    lines = [
        f"{verdict.line()} (`snakemake -j2 fast_vs_paper`, seeds {seeds}).",
        "Part 1, no systematic difference: "
        + (
            f"smallest Holm-adjusted p {smallest.p_holm:.3g} ({METRICS[smallest.metric]}) "
            f"over {len(tested)} metrics."
            if smallest
            else "no metric could be tested."
        ),
        f"Part 2, differences no larger than chance: {chance.flagged} of {chance.cells} "
        f"counted cells flagged (95th percentile under chance: {chance.limit}); "
        f"{chance.big} large significant shift(s).",
    ]
    if claims is not None:
        lines.append(
            f"Part 3, same conclusions: {int(claims['agree'].sum())} of {len(claims)} "
            "claims with the same verdict in both modes' grids."
        )
    else:
        lines.append("Part 3, same conclusions: not run.")
    if points is not None and not points.empty:
        result = shadow.summary(points)
        lines.append(
            f"Part 4, Townsend shadow fits: {result['within']} of {result['points']} points "
            f"within {shadow.TOLERANCE:.0%} of the paper fit's RMSE."
        )
    else:
        lines.append("Part 4, Townsend shadow fits: not run.")
    return lines
