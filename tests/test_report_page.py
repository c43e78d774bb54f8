"""The reproduction report as a reader meets it: linked from the landing text of
``snakemake --report``, and its claim tables narrow enough to read (the evidence
shortened, its full text in the CSV)."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace
from urllib.parse import quote

import pandas as pd
import yaml
from docutils.core import publish_parts
from jinja2 import Environment
from workflow_runs import REPO

from gpal.config import plan
from gpal.studies.paper.report import EVIDENCE_CHARS, short_evidence, write_report
from gpal.studies.paper.values import REFERENCE_CLAIM_COLUMNS


def landing_html(report_files: list[str]) -> str:
    """workflow/report/workflow.rst as Snakemake renders it for a report holding
    ``report_files``: Jinja with the config and the files, then docutils, after the
    link targets Snakemake appends (one per file, named by the file's name)."""
    files = [SimpleNamespace(target=Path(path).name, path=path) for path in report_files]
    links = "".join(
        f"\n.. _{f.target}: javascript:app.showResultInfo('{quote(f.path, safe='')}')\n"
        for f in files
    )
    config = yaml.safe_load((REPO / "workflow" / "config.yaml").read_text())
    config["metrics"] = {"min_settled": plan.min_settled(config)}  # as common.smk fills it
    text = (REPO / "workflow" / "report" / "workflow.rst").read_text() + links
    rst = (
        Environment()
        .from_string(text)
        .render(snakemake=SimpleNamespace(config=config), categories={}, files=files)
    )
    return publish_parts(rst, writer_name="html")["html_body"]


def test_the_landing_text_links_the_reproduction_report() -> None:
    html = landing_html(["results/reproduction.html", "results/figures/surfaces.png"])
    link = re.search(
        r'<a class="reference external" href="([^"]+)">the reproduction\s+report</a>', html
    )
    assert link is not None, html
    assert link.group(1) == "javascript:app.showResultInfo('results%2Freproduction.html')"
    assert "system-message" not in html  # docutils found every target


def test_without_the_reproduction_page_the_landing_text_has_no_broken_link() -> None:
    html = landing_html(["results/figures/surfaces.png"])
    assert "the paper's claims beside our values" in html
    assert "system-message" not in html and "reproduction.html" not in html


def _table_cells(html: str) -> list[list[list[str]]]:
    """Every table of an HTML page: its rows (header first), each a list of cell texts."""
    tables = []
    for table in re.findall(r"<table>(.*?)</table>", html, re.S):
        rows = re.findall(r"<tr>(.*?)</tr>", table, re.S)
        tables.append([re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", row, re.S) for row in rows])
    return tables


def test_the_page_shows_short_evidence_and_the_csv_all_of_it(
    parabola_database: Path, tmp_path: Path
) -> None:
    out = tmp_path / "reproduction.md"
    html, csv = tmp_path / "reproduction.html", tmp_path / "reproduction.csv"
    write_report(parabola_database, out, csv, tmp_path / "h.txt", out_html=html, figures=False)
    claims = pd.read_csv(csv, keep_default_na=False)
    assert (claims.evidence.str.len() > EVIDENCE_CHARS).any()  # something to shorten
    tables = _table_cells(html.read_text())
    assert max(len(rows[0]) for rows in tables) <= len(REFERENCE_CLAIM_COLUMNS) - 1
    claim_tables = [rows for rows in tables if rows[0][0] == "claim"]
    shown = [row[rows[0].index("evidence")] for rows in claim_tables for row in rows[1:]]
    assert len(shown) == len(claims)
    assert all(len(cell) <= EVIDENCE_CHARS for cell in shown)
    assert shown == [short_evidence(e).replace("&", "&amp;") for e in claims.evidence]
    assert "reproduction.csv</code> holds it in full" in html.read_text()
    assert "reproduction.csv` holds it in full" in out.read_text()
