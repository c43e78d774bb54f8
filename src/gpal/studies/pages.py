"""Report pages: a document written once as a list of parts, rendered as Markdown and as
a self-contained HTML page (figures embedded, so the page reads the same inside
``snakemake --report``).

A figure in a format a browser's ``<img>`` shows (PNG, SVG) is drawn in the page; a PDF,
which it does not, is embedded as an object the browser's PDF viewer shows, with a link
that saves it, and Markdown links to it (:mod:`gpal.figures.formats`)."""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from gpal.figures.formats import FIGURE_FORMATS, figure_format, is_image


@dataclass(frozen=True)
class Part:
    """One piece of the report: a heading, a paragraph, a bullet list, a table or a figure,
    written once and rendered both as Markdown and as HTML."""

    kind: str  # "h1", "h2", "p", "ul", "table", "img"
    value: object


def markdown(parts: Sequence[Part]) -> str:
    lines: list[str] = []
    for part in parts:
        if part.kind in ("h1", "h2"):
            lines += [f"{'#' * int(part.kind[1])} {part.value}", ""]
        elif part.kind == "p":
            lines += [str(part.value), ""]
        elif part.kind == "ul":
            lines += [*[f"- {item}" for item in part.value], ""]  # type: ignore[attr-defined]
        elif part.kind == "table":
            lines += [markdown_table(part.value), ""]  # type: ignore[arg-type]
        else:
            lines += [figure_line(Path(str(part.value)).stem, str(part.value)), ""]
    return "\n".join(lines)


def figure_line(alt: str, path: str) -> str:
    """A figure in Markdown: an image where a viewer can draw its format, else a link."""
    return f"![{alt}]({path})" if is_image(path) else f"[{alt} ({Path(path).suffix[1:]})]({path})"


def markdown_table(
    frame: pd.DataFrame, floatfmt: str = ".3g", *, compact: bool = False, empty: str = ""
) -> str:
    """``frame`` as a Markdown pipe table, without its index: the one table renderer of
    gpal's pages. Every "|" in a cell is escaped (so no cell splits in two) and floats
    are written with ``floatfmt``. By default the columns are padded to line up in the
    raw text (pandas' ``to_markdown``); ``compact`` writes each cell as it is, a missing
    number as "—" (the benchmark pages, whose rows are read by tests). A frame without
    rows is ``empty`` if given, else a table of its header alone."""
    if frame.empty and empty:
        return empty
    frame = frame.map(lambda v: v.replace("|", "\\|") if isinstance(v, str) else v)
    if not compact:
        return frame.to_markdown(index=False, floatfmt=floatfmt)

    def cell(value: object) -> str:
        if isinstance(value, float | np.floating):
            return format(value, floatfmt) if np.isfinite(value) else "—"
        return str(value)

    rows = [
        [str(c) for c in frame.columns],
        *([cell(v) for v in r] for r in frame.itertuples(False)),
    ]
    lines = ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join([lines[0], "|" + "---|" * len(frame.columns), *lines[1:]])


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


def _html_figure(figure: Path, name: str) -> str:
    """The figure file ``figure`` (``name`` in the document) as a data URI: an image, or
    for a PDF an object with a link that saves it; a note where the file is missing."""
    if not figure.exists():
        return f"<p>(figure {html.escape(name)} not drawn in this run)</p>"
    kind = figure_format(figure)
    mime = FIGURE_FORMATS[kind] if kind else "application/octet-stream"
    uri = f"data:{mime};base64,{base64.b64encode(figure.read_bytes()).decode()}"
    alt = html.escape(figure.stem)
    if is_image(figure):
        return f'<p><img alt="{alt}" src="{uri}"></p>'
    link = f'<a download="{html.escape(figure.name)}" href="{uri}">{html.escape(figure.name)}</a>'
    return (
        f'<p><object title="{alt}" data="{uri}" type="{mime}" width="100%" height="600">'
        f"{link}</object><br>{link}</p>"
    )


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
            body.append(_html_figure(base / str(part.value), str(part.value)))
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{title}</title>'
        f"<style>{HTML_STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )
