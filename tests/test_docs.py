"""The repository describes itself: the method, the licence, no path outside the clone.

A clone elsewhere has none of the workspace around this one, so the README, the data
notes, the method description and every docstring or comment in the code must name no
path outside the repository; the raw-data mirror is the one optional exception, and it
is only a default in workflow/config.yaml.
"""

from __future__ import annotations

import re
import tomllib

import pytest
from workflow_runs import REPO

from gpal.traces import schema as trace_schema

#: The workspace's folders beside the repository (the specification, the paper, the data).
OUTSIDE = re.compile(r"\.\./(shared|paper|spec)\b|ALGORITHM\.md")


def _documents() -> list[str]:
    paths = [REPO / "README.md", *(REPO / d / "README.md" for d in ("data", "results"))]
    paths += sorted(REPO.glob("docs/*.md"))
    for pattern in ("src/**/*.py", "src/**/*.sql", "workflow/**/*.smk", "workflow/**/*.rst"):
        paths += sorted(REPO.glob(pattern))
    return [str(p.relative_to(REPO)) for p in paths]


@pytest.mark.parametrize("relative", _documents())
def test_names_no_path_outside_the_repository(relative: str) -> None:
    text = (REPO / relative).read_text()
    hits = [m.group(0) for m in OUTSIDE.finditer(text)]
    assert not hits, f"{relative} names {hits}: cite docs/algorithm.md or a repository path"


def test_method_description_covers_every_departure() -> None:
    text = (REPO / "docs" / "algorithm.md").read_text()
    for section in ("## Surfaces", "### Lunar crop", "### Model and fitting", "### Strategies"):
        assert section in text
    assert "Settling rule" in text
    numbers = [int(k) for k in re.findall(r"^\| D(\d+) \|", text, re.M)]
    assert numbers == list(range(1, len(numbers) + 1)), "D-entries are not D1, D2, ... in order"
    assert len(numbers) >= 23
    span = f"(D1-D{len(numbers)})"
    for doc in (REPO / "README.md", REPO / "docs" / "algorithm.md"):
        assert span in doc.read_text(), f"{doc.name} does not cite the departures as {span}"


def test_licence_file_matches_pyproject() -> None:
    licence = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["license"]
    assert licence == {"text": "MIT"}
    assert (REPO / "LICENSE").read_text().startswith("MIT License\n")


def test_every_trace_column_is_described_in_schema_order() -> None:
    assert list(trace_schema.COLUMN_DOCS) == trace_schema.TRACE_SCHEMA.names
    assert all(text.strip() for text in trace_schema.COLUMN_DOCS.values())


def test_results_readme_lists_the_trace_columns_as_described_in_code() -> None:
    text = (REPO / "results" / "README.md").read_text()
    block = re.search(r"<!-- trace-columns:start -->\n(.*?)<!-- trace-columns:end -->", text, re.S)
    assert block, "results/README.md has no trace-columns block"
    listed = [line.removeprefix("- ") for line in block.group(1).splitlines()]
    assert listed == trace_schema.trace_column_lines(), (
        "results/README.md's trace columns differ from gpal.traces.schema.COLUMN_DOCS: rewrite the "
        "block with gpal.studies.readme_blocks.replace_block(Path('results/README.md'), "
        "'trace-columns', gpal.traces.schema.trace_column_lines())"
    )


def _quick_start_commands() -> list[str]:
    """The shell commands of the README's "Quick start" code blocks."""
    readme = (REPO / "README.md").read_text()
    section = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)```", section, flags=re.S)
    return [line for block in blocks for line in block.splitlines() if line.strip()]


def test_ci_runs_the_quick_start_commands_exactly() -> None:
    commands = _quick_start_commands()
    assert len(commands) == 2, commands
    assert commands[0].endswith("&& snakemake -j2"), "the first command builds the whole study"
    ci = (REPO / ".ci" / "run").read_text().splitlines()
    for command in commands:
        assert command in ci, f".ci/run does not run the README's command {command!r}"


def test_the_readmes_table_list_names_every_table_and_view_of_the_database() -> None:
    """The README's "Tables:" paragraph names each table and view the database holds
    (gpal.database.columns.TABLES, the source its descriptions come from)."""
    from gpal.database.columns import TABLES

    readme = (REPO / "README.md").read_text()
    listed = readme[readme.index("\nTables: ") : readme.index("**The database is derived.**")]
    missing = [name for name in TABLES if f"`{name}`" not in listed]
    assert not missing, f"README's table list misses {missing}"


def test_the_readmes_horizon_enum_is_the_default_studys_horizons_in_order() -> None:
    """The README gives the values of `horizon_enum` for the default study: the horizons
    the default config runs (and its validation), in the database's order."""
    import yaml

    from gpal.config.plan import with_declared_horizons
    from gpal.strategies import REGISTRY
    from gpal.strategies.horizons import horizon_order

    config = yaml.safe_load((REPO / "workflow" / "config.yaml").read_text())
    strategies = with_declared_horizons(config["strategies"], REGISTRY)
    horizons = {h for entry in strategies.values() for h in entry["horizons"]}
    readme = (REPO / "README.md").read_text()
    stated = re.search(r"\(the default study's: ([^)]*)\)", readme)
    assert stated, "README no longer states the default study's horizons"
    assert stated.group(1).split(", ") == horizon_order(horizons)
