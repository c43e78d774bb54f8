"""May ``fit: fast`` stand in for ``fit: paper``? The four-part rule of docs/fit_modes.md
on paired traces, written as a report, CSVs, two figures and a headline.

Parts 1-2 compare the gpal traces of seeds 12-23 in both modes
(:mod:`gpal.validation.traces`, judged by :mod:`gpal.validation.rule`); part 3 compares the
reproduction verdicts of the default grid run in each mode (``--claims``); part 4 reads
the Townsend shadow-fit tables (``--shadow``, :mod:`gpal.validation.shadow`). Usage::

    gpal bench compare-fit-modes --traces-dir results/validation \\
        --out-dir results/benchmarks [--surfaces-dir data/surfaces | --raw-dir DIR]
    gpal bench compare-fit-modes --traces FILE... --surfaces FILE... \\
        --shadow FILE... --claims PAPER_CSV FAST_CSV --min-settled 10 --out-dir DIR
                                                                    (the Snakemake rule)
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from gpal.database.metrics import MIN_SETTLED
from gpal.figures.formats import DEFAULT_FORMAT
from gpal.files import write_csv, write_text
from gpal.validation import figures as fit_figures
from gpal.validation import rule as fit_rule
from gpal.validation import shadow
from gpal.validation.report import cells_table, headline_lines, information_lines, markdown
from gpal.validation.rule import Verdict
from gpal.validation.traces import (
    FactsLookup,
    metrics_of,
    paired,
    path_agreement,
    read_tables,
)


def run(
    index: pd.DataFrame,
    out_dir: Path,
    facts: FactsLookup,
    min_settled: int = MIN_SETTLED,
    shadow_tables: Sequence[Path] | None = None,
    claims_tables: tuple[Path, Path] | None = None,
    figure_format: str = DEFAULT_FORMAT,
) -> Verdict:
    """Judge the indexed traces (and the optional parts 3 and 4); write the report,
    ``fast_vs_paper.csv`` (parts 1-2 by cell), the claims and shadow CSVs and the two
    figures ``fast_vs_paper_{cells,shadow}`` in format ``figure_format``. Return the
    verdict."""
    metrics = metrics_of(paired(index), facts, min_settled)
    cells = fit_rule.judge_cells(metrics, facts)
    tests = fit_rule.systematic_tests(cells)
    chance = fit_rule.chance_test(cells)
    claims = None
    if claims_tables is not None:
        claims = fit_rule.claims_agreement(*(pd.read_csv(p) for p in claims_tables))
    points = read_tables(shadow_tables) if shadow_tables is not None else None
    verdict = Verdict(
        systematic=fit_rule.systematic_passed(tests),
        chance=chance.passed,
        claims=None
        if claims is None
        else int(claims["agree"].sum()) >= fit_rule.MIN_AGREEING_CLAIMS,
        shadow=None if points is None else bool(shadow.summary(points)["passed"]),
    )
    seeds = sorted(metrics["seed"].unique()) if not metrics.empty else []
    seed_text = f"{seeds[0]}-{seeds[-1]}" if seeds else "(none)"
    out_dir.mkdir(parents=True, exist_ok=True)
    write_csv(cells_table(cells, tests), out_dir / "fast_vs_paper.csv")
    write_csv(
        claims if claims is not None else pd.DataFrame(), out_dir / "fast_vs_paper_claims.csv"
    )
    shadow_points = points if points is not None else pd.DataFrame()
    write_csv(shadow_points, out_dir / "fast_vs_paper_shadow.csv")
    figures = {kind: f"fast_vs_paper_{kind}.{figure_format}" for kind in ("cells", "shadow")}
    fit_figures.plot_shadow(shadow_points, out_dir / figures["shadow"])
    fit_figures.plot_cells(cells, out_dir / figures["cells"])
    information = information_lines(metrics, path_agreement(index))
    report = markdown(
        verdict, seed_text, tests, cells, chance, claims, points, information, figures
    )
    write_text(out_dir / "fast_vs_paper.md", report)
    headline = headline_lines(verdict, seed_text, tests, chance, claims, points)
    write_text(out_dir / "fast_vs_paper_headline.txt", "\n".join(headline) + "\n")
    return verdict
