"""The file formats gpal writes figures in: the config's `figures.format` (its schema's
allowed values are these), the suffix a `gpal plot --out` file must have, and the MIME
type a self-contained report page embeds each with. Animations are GIFs, apart from
these (:mod:`gpal.figures.animate`).
"""

from __future__ import annotations

from pathlib import Path

#: Each figure format (a file suffix without its dot) and its MIME type. A browser's
#: ``<img>`` and a Markdown image show the ``image/`` ones; a PDF is linked instead.
FIGURE_FORMATS: dict[str, str] = {
    "png": "image/png",
    "pdf": "application/pdf",
    "svg": "image/svg+xml",
}
#: The format of a command's own figure files unless told otherwise (the workflow's
#: comes from its config, workflow/config.yaml).
DEFAULT_FORMAT = "png"


def figure_format(path: Path | str) -> str | None:
    """The figure format ``path``'s suffix names (case ignored), None for any other."""
    suffix = Path(path).suffix.lower().removeprefix(".")
    return suffix if suffix in FIGURE_FORMATS else None


def format_problem(path: Path | str, option: str) -> str | None:
    """Why ``path`` (given with ``option``) cannot be a figure file, None if it can."""
    if figure_format(path) is not None:
        return None
    wanted = ", ".join(f".{name}" for name in FIGURE_FORMATS)
    return f"{option} {path}: a figure is written as one of {wanted}: give the file one of them"


def is_image(path: Path | str) -> bool:
    """Whether an ``<img>`` (and a Markdown image) can show the figure at ``path``."""
    name = figure_format(path)
    return name is not None and FIGURE_FORMATS[name].startswith("image/")
