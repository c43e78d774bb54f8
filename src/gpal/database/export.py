"""Export the database's ``summary`` and ``metrics`` tables as CSV, Markdown and HTML
files (the HTML pages are what the Snakemake report shows)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from gpal.database.read import connect_read_only
from gpal.files import write_csv, write_text
from gpal.studies.pages import markdown_table

#: A minimal style for the exported HTML tables (read inside ``snakemake --report``).
TABLE_STYLE = (
    "body{font-family:sans-serif;margin:1em}table{border-collapse:collapse;font-size:0.85em}"
    "th,td{border:1px solid #bbb;padding:0.2em 0.45em;text-align:right}th{background:#eee}"
)


def html_table_page(frame: pd.DataFrame, title: str, note: str) -> str:
    """A self-contained HTML page holding ``frame`` as a table, under a title and a note."""
    table = frame.to_html(index=False, float_format=lambda v: f"{v:.4g}", na_rep="", border=0)
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{title}</title>'
        f"<style>{TABLE_STYLE}</style></head><body><h1>{title}</h1><p>{note}</p>\n"
        f"{table}\n</body></html>\n"
    )


EXPORTS = {
    "summary": (
        "SELECT * FROM summary ORDER BY surface, strategy, horizon",
        "Per surface, strategy and horizon (numeric order): trials, convergence rate, and the "
        "median and interquartile range of each metric over converged trials.",
    ),
    "metrics": (
        "SELECT * FROM metrics ORDER BY surface, strategy, horizon, seed",
        "One row per trial: whether it converged, and its metrics (docs/algorithm.md "
        "'Metrics'); convergence metrics are empty for a trial that never converged.",
    ),
}


def export_summary(database: Path, out_dir: Path) -> list[Path]:
    """Write ``summary`` and ``metrics`` into ``out_dir``: ``summary.{csv,md,html}`` and
    ``metrics.{csv,html}`` (the HTML pages are what the Snakemake report shows); return
    the paths."""
    out_dir = Path(out_dir)
    with connect_read_only(database) as con:
        frames = {name: con.execute(query).df() for name, (query, _) in EXPORTS.items()}
    written = []
    for name, frame in frames.items():
        csv_path = out_dir / f"{name}.csv"
        write_csv(frame, csv_path)
        html_path = out_dir / f"{name}.html"
        write_text(html_path, html_table_page(frame, f"{name} table", EXPORTS[name][1]))
        written += [csv_path, html_path]
    md_path = out_dir / "summary.md"
    write_text(md_path, markdown_table(frames["summary"], ".4g") + "\n")
    return [*written, md_path]
