"""Generated README blocks: the lines between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->`` (one README holds several: the reproduction headline, the
fast-vs-paper verdict, the benchmarks), rewritten from the file that holds them."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from gpal.files import write_text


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
