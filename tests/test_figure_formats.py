"""The figure formats (config `figures.format`, gpal.figures.formats): `gpal plot` writes
the format its --out suffix names and refuses any other suffix in one line; the report
pages show and link a figure of each format; a format the config names that gpal cannot
write is one `config:` line. (The workflow's planned figure files follow the key:
tests/test_study_configs.py.)"""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import CHEAP_FIT, small_database
from workflow_runs import gpal_in_process

from gpal.figures.formats import FIGURE_FORMATS
from gpal.studies.pages import Part, markdown, render_html
from gpal.trial.simulate import TrialConfig


@pytest.fixture(scope="module")
def one_trial_database(tmp_path_factory: pytest.TempPathFactory, make_surface) -> Path:
    """The database of one short gpal trial on a noiseless 5 x 5 surface named parabola
    (a surface of the reproduction report, so that `gpal report` gives it a section)."""
    surface = make_surface(5, noise="none", name="parabola")
    config = TrialConfig("parabola", "gpal", "1", seed=0, n0=3, fit=CHEAP_FIT)
    database, _ = small_database(tmp_path_factory.mktemp("one_trial"), surface, [config])
    return database


#: The first bytes of a file of each vector format.
MAGIC = {"pdf": b"%PDF-", "svg": b"<?xml"}


@pytest.mark.parametrize("suffix", sorted(MAGIC))
def test_gpal_plot_writes_the_format_its_out_suffix_names(
    one_trial_database: Path, tmp_path: Path, suffix: str
) -> None:
    out = tmp_path / f"surfaces.{suffix}"
    done = gpal_in_process(
        "plot", "surfaces", "--database", str(one_trial_database), "--out", str(out), cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    data = out.read_bytes()
    assert data.startswith(MAGIC[suffix]), data[:40]
    assert suffix != "svg" or b"<svg" in data[:1000]


def test_a_png_figure_is_drawn_at_200_dpi(one_trial_database: Path, tmp_path: Path) -> None:
    """Journals ask for 200 dpi or more of a raster figure: gpal's PNGs carry that."""
    from PIL import Image

    out = tmp_path / "surfaces.png"
    done = gpal_in_process(
        "plot", "surfaces", "--database", str(one_trial_database), "--out", str(out), cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    with Image.open(out) as image:
        assert [round(value) for value in image.info["dpi"]] == [200, 200]


@pytest.mark.parametrize("name", ["surfaces.gif", "surfaces.jpg", "surfaces"])
def test_a_figure_suffix_gpal_does_not_write_is_one_line_before_the_database_is_read(
    tmp_path: Path, name: str
) -> None:
    """`gpal plot --out` and `gpal stopping --figure` take .png, .pdf or .svg: any other
    suffix is one line naming them, before the database is opened (a missing one here),
    and nothing is written."""
    missing = str(tmp_path / "none.duckdb")
    runs = {
        "--out": ["plot", "surfaces", "--database", missing, "--out", str(tmp_path / name)],
        "--figure": ["stopping", "--database", missing, "--out", str(tmp_path / "s.md"),
                     "--csv", str(tmp_path / "s.csv"), "--trials-csv", str(tmp_path / "t.csv"),
                     "--figure", str(tmp_path / name)],
    }  # fmt: skip
    for option, argv in runs.items():
        done = gpal_in_process(*argv, cwd=tmp_path)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1, done.stderr
        assert lines[0] == (
            f"gpal: error: {option} {tmp_path / name}: a figure is written as one of "
            ".png, .pdf, .svg: give the file one of them"
        )
    assert list(tmp_path.iterdir()) == []


def test_the_reproduction_report_shows_its_figures_in_the_format_it_is_given(
    one_trial_database: Path, tmp_path: Path
) -> None:
    """`gpal report --figure-format svg` names figures/SURFACE_learning_curves.svg in the
    Markdown and embeds that SVG in the HTML page."""
    figure = tmp_path / "figures" / "parabola_learning_curves.svg"
    database = str(one_trial_database)
    drawn = gpal_in_process(
        "plot", "learning-curves", "--database", database, "--surface", "parabola",
        "--out", str(figure), cwd=tmp_path,
    )  # fmt: skip
    assert drawn.returncode == 0, drawn.stderr
    done = gpal_in_process(
        "report", "--database", database, "--out", "r.md", "--html", "r.html",
        "--figure-format", "svg", cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    markdown_text = (tmp_path / "r.md").read_text()
    assert "![parabola_learning_curves](figures/parabola_learning_curves.svg)" in markdown_text
    assert 'src="data:image/svg+xml;base64,' in (tmp_path / "r.html").read_text()
    assert ".png" not in markdown_text


def test_a_page_draws_png_and_svg_figures_and_embeds_a_pdf_with_a_link(tmp_path: Path) -> None:
    (tmp_path / "figures").mkdir()
    for name in FIGURE_FORMATS:
        (tmp_path / "figures" / f"f.{name}").write_bytes(b"figure bytes")
    parts = [Part("img", f"figures/f.{name}") for name in FIGURE_FORMATS]
    page = render_html(parts, "t", tmp_path)
    assert page.count('<p><img alt="f" src="data:image/png;base64,') == 1
    assert page.count('<p><img alt="f" src="data:image/svg+xml;base64,') == 1
    assert page.count('<object title="f" data="data:application/pdf;base64,') == 1
    assert '<a download="f.pdf" href="data:application/pdf;base64,' in page
    assert markdown(parts).strip().split("\n\n") == [
        "![f](figures/f.png)",
        "[f (pdf)](figures/f.pdf)",
        "![f](figures/f.svg)",
    ]


def test_a_figure_format_the_config_names_is_one_of_gpals() -> None:
    """The schema's enum is FIGURE_FORMATS; any other format is one `config:` line."""
    import yaml

    from gpal.config.settings import SettingsError, check, config_schema

    schema = config_schema()
    assert schema["properties"]["figures"]["properties"]["format"]["enum"] == list(FIGURE_FORMATS)
    config = yaml.safe_load((Path(__file__).parents[1] / "workflow" / "config.yaml").read_text())
    check(config, schema)
    assert config["figures"] == {"format": "png"}
    config["figures"]["format"] = "gif"
    with pytest.raises(SettingsError) as failure:
        check(config, schema)
    assert str(failure.value) == (
        "config: figures.format: 'gif' is not one of ['png', 'pdf', 'svg']: fix it "
        "(see gpal/config/config.schema.yaml)"
    )
