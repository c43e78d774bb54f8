"""The reproduction report on the tiny run: structure, verdict vocabulary, computed values."""

from __future__ import annotations

import re
import subprocess
import sys

import duckdb
import pandas as pd
import pytest
from workflow_runs import TINY_RESULTS, snakemake

from gpal.cli import EXIT_USAGE
from gpal.studies.causes import CAUSES
from gpal.studies.paper.claims import CLAIMS, SURFACE_TITLES
from gpal.studies.readme_blocks import update_readme
from gpal.studies.verdicts import NOT, NOT_RUN, PARTLY, REPRODUCED, range_verdict

pytestmark = pytest.mark.pipeline


@pytest.fixture(scope="module")
def report_run(tiny_run):
    """The tiny run with the `reproduction` target built (rule all includes it)."""
    assert (tiny_run / TINY_RESULTS / "reproduction.md").exists()
    return tiny_run


def test_report_has_one_section_per_surface_and_the_claim_table(report_run):
    text = (report_run / TINY_RESULTS / "reproduction.md").read_text()
    for surface in ("parabola_noisy", "lunar_3km"):
        assert f"## {SURFACE_TITLES[surface]}" in text
        assert f"figures/{surface}_learning_curves.png" in text
        assert (report_run / TINY_RESULTS / "figures" / f"{surface}_learning_curves.png").exists()
    assert "## Noiseless Townsend" not in text  # not in the tiny config
    assert "| claim" in text and "| verdict" in text
    assert "Can model error converge without a true reference model?" in text


def test_report_csv_twin_matches_the_claims(report_run):
    table = pd.read_csv(report_run / TINY_RESULTS / "reproduction.csv")
    assert list(table.columns) == [
        "surface", "claim", "paper", "ours", "verdict", "reason", "cause", "evidence"
    ]  # fmt: skip
    assert set(table.verdict) <= {REPRODUCED, PARTLY, NOT, NOT_RUN}
    expected = [c.text for c in CLAIMS if c.surface in {"parabola_noisy", "lunar_3km", "all"}]
    assert table.claim.tolist() == expected


def test_every_claim_not_reproduced_has_one_of_the_four_causes_and_its_figure(report_run):
    table = pd.read_csv(report_run / TINY_RESULTS / "reproduction.csv", keep_default_na=False)
    missed = table[table.verdict.isin([PARTLY, NOT])]
    assert len(missed) > 0
    assert set(missed.cause) <= set(CAUSES) and (missed.evidence.str.len() > 20).all()
    for row in missed[missed.cause == "unexplained"].itertuples():
        assert row.evidence.startswith("checked: ") and "published-definition" in row.evidence
    assert (table[~table.verdict.isin([PARTLY, NOT])].cause == "").all()
    second = (report_run / TINY_RESULTS / "reproduction_headline.txt").read_text().splitlines()[1]
    counts = missed.cause.value_counts()
    assert second == (
        f"Causes of the {len(missed)} claims not reproduced (measured, see the table): "
        + ", ".join(f"{cause} {counts.get(cause, 0)}" for cause in CAUSES)
        + "."
    )


def test_headline_counts_are_those_of_the_table(report_run):
    table = pd.read_csv(report_run / TINY_RESULTS / "reproduction.csv")
    checked = table[table.verdict != NOT_RUN]
    first = (report_run / TINY_RESULTS / "reproduction_headline.txt").read_text().splitlines()[0]
    numbers = [int(n) for n in re.findall(r"\d+", first)]
    counts = checked.verdict.value_counts()
    assert numbers[:4] == [
        len(checked),
        counts.get(REPRODUCED, 0),
        counts.get(PARTLY, 0),
        counts.get(NOT, 0),
    ]
    # the tiny config runs parabola_noisy and lunar_3km only: the others are named
    assert "claims on parabola, townsend, townsend_noisy, lunar_6km not checked" in first


def test_found_minimum_claim_is_computed_from_metrics(report_run):
    with duckdb.connect(str(report_run / TINY_RESULTS / "gpal.duckdb"), read_only=True) as con:
        found = con.execute(
            "SELECT strategy, horizon, avg((abs(min_error) < 1e-9)::INT) AS rate FROM metrics "
            "WHERE surface = 'lunar_3km' AND strategy = 'gpal' GROUP BY ALL ORDER BY horizon"
        ).df()
    table = pd.read_csv(report_run / TINY_RESULTS / "reproduction.csv")
    row = table[table.claim.str.startswith("the GPAL strategies can consistently identify")]
    for horizon, rate in zip(found.horizon, found.rate, strict=True):
        name = {"1": "NN", "3": "local", "global": "global"}[horizon]
        assert f"GPAL {name} {100 * rate:.0f}%" in row.ours.iloc[0]


def test_range_verdict_rules():
    import numpy as np

    assert range_verdict(np.array([60.0, 70.0, 80.0]), 54, 107) == REPRODUCED
    assert range_verdict(np.array([100.0, 120.0, 130.0]), 54, 107) == PARTLY
    assert range_verdict(np.array([150.0, 160.0]), 54, 107) == NOT
    assert range_verdict(np.array([]), 54, 107) == NOT


def test_update_readme_replaces_only_the_headline_block(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("top\n<!-- headline:start -->\n- old\n<!-- headline:end -->\nbottom\n")
    headline = tmp_path / "h.txt"
    headline.write_text("one\ntwo\nthree\n")
    update_readme(readme, headline)
    assert readme.read_text() == (
        "top\n<!-- headline:start -->\n- one\n- two\n- three\n<!-- headline:end -->\nbottom\n"
    )
    readme.write_text("<!-- headline:start -->\n- a\n<!-- headline:end -->\n<!-- fast:start -->\n")
    missing = re.escape("no <!-- fast:start --> ... <!-- fast:end --> block")
    with pytest.raises(ValueError, match=missing):
        update_readme(readme, headline, block="fast")
    readme.write_text(readme.read_text() + "<!-- fast:end -->\n")
    update_readme(readme, headline, block="fast")
    assert readme.read_text() == (
        "<!-- headline:start -->\n- a\n<!-- headline:end -->\n"
        "<!-- fast:start -->\n- one\n- two\n- three\n<!-- fast:end -->\n"
    )


def test_report_target_reruns_from_the_database_alone(report_run, tmp_path):
    """`gpal report` on the run's database alone writes the run's report again, byte for
    byte (into a folder of its own, under the same names, which the report cites)."""
    again = tmp_path / "again"
    again.mkdir()
    out = again / "reproduction.md"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "gpal.cli",
            "report",
            "--database",
            f"{TINY_RESULTS}/gpal.duckdb",
            "--out",
            str(out),
            "--csv",
            str(again / "reproduction.csv"),
            "--headline",
            str(again / "reproduction_headline.txt"),
        ],
        cwd=report_run,
        check=True,
        capture_output=True,
    )
    assert out.read_text() == (report_run / TINY_RESULTS / "reproduction.md").read_text()
    assert "Nothing to be done" in snakemake(report_run, "-n", "reproduction").stdout


def test_a_report_written_elsewhere_leaves_the_studys_own_outputs_alone(report_run, tmp_path):
    """`gpal report --out elsewhere.md` writes its CSV and headline beside it; the study's
    results folder's reproduction.* stay byte-identical and Snakemake plans nothing."""
    results = report_run / TINY_RESULTS
    before = {p.name: p.read_bytes() for p in results.glob("reproduction*")}
    subprocess.run(
        [sys.executable, "-m", "gpal.cli", "report", "--database", f"{TINY_RESULTS}/gpal.duckdb",
         "--out", str(tmp_path / "elsewhere.md")],
        cwd=report_run, check=True, capture_output=True,
    )  # fmt: skip
    assert {p.name for p in tmp_path.iterdir()} == {
        "elsewhere.md", "elsewhere.csv", "elsewhere_headline.txt"
    }  # fmt: skip
    assert {p.name: p.read_bytes() for p in results.glob("reproduction*")} == before
    assert "Nothing to be done" in snakemake(report_run, "-n", "reproduction").stdout


def test_report_on_a_database_without_the_build_table_names_the_rebuild(report_run, tmp_path):
    old = tmp_path / "old.duckdb"
    old.write_bytes((report_run / TINY_RESULTS / "gpal.duckdb").read_bytes())
    with duckdb.connect(str(old)) as con:
        con.execute("DROP TABLE build")
    out = tmp_path / "old.md"
    outputs = ["--out", str(out), "--csv", str(tmp_path / "c"), "--headline", str(tmp_path / "h")]
    result = subprocess.run(
        [sys.executable, "-m", "gpal.cli", "report", "--database", str(old), *outputs],
        cwd=report_run,
        capture_output=True,
        text=True,
    )
    assert result.returncode == EXIT_USAGE
    assert len(result.stderr.strip().splitlines()) == 1
    assert "no build table" in result.stderr and "gpal build-db" in result.stderr
    assert not out.exists()
