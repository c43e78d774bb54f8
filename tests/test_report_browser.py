"""The HTML report (``snakemake --report``) in a real browser: headless Chromium through
Selenium, as a reader would open it.

The page must load and open on the run's facts (fit mode, trial count, commit, date),
the browser console must hold no error (level SEVERE: a script error, a resource that
failed to load), and the reproduction report must be reachable through the report's own
menu (Reproduction > Other > the eye button of the run's ``reproduction.html``) and show
the claim table, row for row as in ``results/reproduction.csv`` (its evidence shortened
as the page shows it), with its figures drawn.

The report is the tiny run's (``tiny_run``), built here into a temporary folder. With
``GPAL_REPORT_HTML=results/report.html`` the same checks run on a report built
elsewhere (e.g. a full run's); its facts and claims are read from the folder it lies in.

Needs Debian's ``chromium`` and ``chromium-driver`` (``apt-get install chromium
chromium-driver``); Selenium is pointed at both, so it never downloads a browser or a
driver. Without them the module is skipped with the reason, unless
``GPAL_REQUIRE_BROWSER`` is set (``.ci/run`` sets it after installing both): then it
fails, so that CI cannot pass without having run it.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.remote.webdriver import WebDriver
from selenium.webdriver.support import expected_conditions as ec
from selenium.webdriver.support.ui import WebDriverWait
from workflow_runs import TINY_RESULTS, snakemake

from gpal.studies.paper.report import short_evidence

pytestmark = pytest.mark.pipeline

#: Seconds to wait for each step of the page: an idle machine needs about one, a loaded
#: one (two busy cores) up to half a minute for the 5 MB page.
WAIT = 180
#: The columns of a claim table, as in ``results/reproduction.csv`` without ``surface``.
CLAIM_COLUMNS = ["claim", "paper", "ours", "verdict", "reason", "cause", "evidence"]


@dataclass
class Visit:
    """What the browser saw: the page title, the landing text, the claim tables' rows
    and every figure of the reproduction page (alt text, drawn or not), and the console."""

    title: str
    landing: str
    rows: list[list[str]]
    hidden_rows: int
    figures: list[tuple[str, bool]]
    console: list[dict]


def words(text: str) -> str:
    """``text`` with every run of white space as one blank, as a browser lays it out."""
    return " ".join(text.split())


@pytest.fixture(scope="module")
def browser() -> Iterator[WebDriver]:
    """Headless Debian Chromium driven by Debian's chromedriver, console logged."""
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if chromium is None or driver is None:
        missing = " and ".join(
            name for name, path in (("chromium", chromium), ("chromedriver", driver)) if not path
        )
        reason = f"{missing} not found: apt-get install chromium chromium-driver"
        if os.environ.get("GPAL_REQUIRE_BROWSER"):
            pytest.fail(f"{reason} (GPAL_REQUIRE_BROWSER is set, so the browser test must run)")
        pytest.skip(reason)
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    # --no-sandbox: Chromium refuses to start as root (CI) with its sandbox on;
    # --disable-dev-shm-usage: containers have a small /dev/shm.
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage"):
        options.add_argument(argument)
    options.add_argument("--window-size=1400,1000")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    chrome = webdriver.Chrome(options=options, service=Service(executable_path=driver))
    try:
        yield chrome
    finally:
        chrome.quit()


@pytest.fixture(scope="module")
def report(request: pytest.FixtureRequest, tmp_path_factory) -> tuple[Path, Path]:
    """The report page and the results folder it shows: ``GPAL_REPORT_HTML`` and its
    folder, else the tiny run's report, built into a temporary folder (the run is shared
    by other modules, so nothing is written into it)."""
    given = os.environ.get("GPAL_REPORT_HTML")
    if given:
        page = Path(given).resolve()
        return page, page.parent
    run = request.getfixturevalue("tiny_run")
    page = tmp_path_factory.mktemp("html_report") / "report.html"
    snakemake(run, "--report", str(page))
    return page, run / TINY_RESULTS


@pytest.fixture(scope="module")
def visit(browser: WebDriver, report: tuple[Path, Path]) -> Visit:
    """Open the report, read the landing text, then go to the reproduction report
    through the menu and read its claim tables and figures (shown in an iframe)."""
    page, _ = report
    wait = WebDriverWait(browser, WAIT)
    browser.get(page.as_uri())
    wait.until(lambda b: "These results:" in b.find_element(By.ID, "app").text)
    title = browser.title
    landing = words(browser.find_element(By.ID, "app").text)
    for step in (
        "//nav//span[text()='Reproduction']",
        "//nav//span[text()='Other']",
        f"//tr[td[text()='{TINY_RESULTS}/reproduction.html']]//a[@iconname='eye']",
    ):
        wait.until(ec.element_to_be_clickable((By.XPATH, step))).click()
    wait.until(ec.frame_to_be_available_and_switch_to_it((By.TAG_NAME, "iframe")))
    wait.until(lambda b: b.find_element(By.TAG_NAME, "h1").text == "Reproduction report")
    rows, hidden = [], 0
    for row in browser.find_elements(By.XPATH, "//table[thead/tr/th[1]='claim']/tbody/tr"):
        cells = row.find_elements(By.TAG_NAME, "td")
        rows.append([words(cell.text) for cell in cells])
        hidden += not all(cell.is_displayed() for cell in cells)
    figures = [
        (alt, bool(drawn))
        for alt, drawn in browser.execute_script(
            "return Array.from(document.images).map(i => [i.alt, i.complete && i.naturalWidth > 0])"
        )
    ]
    browser.switch_to.default_content()
    return Visit(title, landing, rows, hidden, figures, browser.get_log("browser"))


def test_report_opens_on_the_run_facts(visit: Visit, report: tuple[Path, Path]) -> None:
    facts = json.loads((report[1] / "run_facts.json").read_text())
    assert visit.title == "Snakemake Report"
    assert (
        f"These results: {facts['trials']} trials, GP fit mode {facts['fit_modes']}, "
        f"commit {facts['commit']} (gpal {facts['gpal_version']}), "
        f"database built {facts['date']}."
    ) in visit.landing


def test_report_shows_the_reproduction_table(visit: Visit, report: tuple[Path, Path]) -> None:
    claims = pd.read_csv(report[1] / "reproduction.csv", dtype=str, keep_default_na=False)
    claims["evidence"] = claims.evidence.map(short_evidence)  # the page shortens it
    expected = [[words(value) for value in row] for row in claims[CLAIM_COLUMNS].values]
    assert visit.rows == expected
    assert visit.hidden_rows == 0


def test_reproduction_figures_are_drawn(visit: Visit) -> None:
    assert visit.figures, "the reproduction page shows no figure"
    assert [alt for alt, drawn in visit.figures if not drawn] == []


def test_browser_console_has_no_errors(visit: Visit) -> None:
    errors = [entry for entry in visit.console if entry["level"] == "SEVERE"]
    assert errors == []
